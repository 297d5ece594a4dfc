// reflex_robot without a simulator: the sample loop, the reaction executor, the answer bookkeeping
// and the watchdog against an in-test backend that integrates the rigid robot's operational-space
// dynamics (core::Model, eq. 1) over memq:// LCM, with a peer that answers as the safety would.
// This executable links reflex_robot and nothing of MuJoCo (tests/robot/CMakeLists.txt checks).
#include <catch2/catch.hpp>
#include <Eigen/Cholesky>

#include <cmath>
#include <string>
#include <vector>

#include "reflex/config/robot_yaml.h"
#include "reflex/config/yaml_reader.h"
#include "reflex/core/imu_model.h"
#include "reflex/joints_t.hpp"
#include "robot_loop.h"

using namespace reflex;
using core::Vec3;
using reflex::safety_cmd_t;
using reflex::status_t;

namespace {

std::string repo(const std::string& p) { return std::string(REFLEX_SOURCE_DIR) + "/" + p; }

// The rigid robot: M_x xdd + c_x + g_x + F_fr_x = J_qa_x^T tau (eq. 1 without contact), advanced
// by semi-implicit Euler in `sub` steps per sample with the torque held, as a drive would.
class RigidBackend final : public robot::Backend {
 public:
  explicit RigidBackend(const core::RobotConfig& cfg, int sub = 10) : model_(cfg), sub_(sub) {}
  const char* name() const override { return "rigid"; }
  void start(const robot::BackendStart& s) override {
    T_ = s.sample_period_s;
    x_ = s.x0_E;
    xd_.setZero();
    started_ = true;
  }
  void platform_state(std::int64_t k, Vec3& x, Vec3& xd) override {
    REQUIRE(k == k_next_);  // the loop's order: one sample after the other
    x = x_;
    xd = xd_;
  }
  void apply_torques(std::int64_t k, const Vec3& tau) override {
    tau_ = tau;
    // Measurements of sample k: the state at t_k and the acceleration tau gives there.
    REQUIRE(model_.kinematics(x_, xd_, ws_));
    model_.dynamics(ws_);
    xdd_ = ws_.M_x.ldlt().solve(model_.motor_wrench(ws_, tau_) - ws_.c_x - ws_.g_x - ws_.F_fr_x);
    for (int i = 0; i < 3; ++i) q_a_[i] = ws_.q[3 * i];
    qd_a_ = ws_.J_qa_x * xd_;
  }
  void measure(std::int64_t k, robot::Measurements& m) override {
    m.q_a_rad = q_a_;
    m.qd_a_radps = qd_a_;
    m.tau_m_Nm = tau_;
    m.imu = true;
    m.imu_k = k;
    const auto& imu = model_.config().imu;
    core::imu_output<double>(x_, xd_, xdd_, imu.position_m, imu.euler_xyz_deg * core::kDegToRad,
                             model_.config().dynamics.gravity_mps2, m.omega_S_radps, m.f_S_mps2);
  }
  void finish_sample(std::int64_t k) override {
    const double h = T_ / sub_;
    for (int s = 0; s < sub_; ++s) {
      REQUIRE(model_.kinematics(x_, xd_, ws_));
      model_.dynamics(ws_);
      const Vec3 a = ws_.M_x.ldlt().solve(model_.motor_wrench(ws_, tau_) - ws_.c_x - ws_.g_x - ws_.F_fr_x);
      xd_ += h * a;
      x_ += h * xd_;
    }
    k_next_ = k + 1;
  }
  robot::BackendStatus status() const override {
    if (fault_at_ >= 0 && k_next_ > fault_at_) return {true, "drive 2: overcurrent (test)"};
    return {};
  }
  void quick_stop(const char* reason) override {
    ++quick_stops;
    quick_stop_k = k_next_ - 1;
    quick_stop_reason = reason;
  }

  bool started_ = false;
  std::int64_t fault_at_ = -1;  // status() reports a fault once this sample is finished
  int quick_stops = 0;
  std::int64_t quick_stop_k = -1;
  std::string quick_stop_reason;
  const Vec3& x() const { return x_; }
  const Vec3& xd() const { return xd_; }

 private:
  core::Model model_;
  core::Workspace ws_;
  int sub_;
  double T_ = 0.0;
  Vec3 x_ = Vec3::Zero(), xd_ = Vec3::Zero(), xdd_ = Vec3::Zero(), tau_ = Vec3::Zero();
  Vec3 q_a_ = Vec3::Zero(), qd_a_ = Vec3::Zero();
  std::int64_t k_next_ = 0;
};

// The safety's side over memq: answers every joints sample with RUN, or with `cmd_at` from sample
// `at` on, or not at all from `silent_from` on. Records what it saw.
struct Peer {
  lcm::LCM& lcm;
  std::int64_t at = -1;
  safety_cmd_t cmd_at{};
  std::int64_t silent_from = -1;
  bool only_at = false;  // cmd_at answers sample `at` only, RUN the others
  bool stale_first = false;  // before each answer to k >= 1, a RUN answering k - 1 again
  std::int64_t out_of_turn_at = -1;  // at this sample, first a latched STOP answering the one before
  std::vector<std::int64_t> seqs, utimes;
  std::vector<Vec3> q;
  std::int64_t imu_msgs = 0;
  explicit Peer(lcm::LCM& l) : lcm(l) {
    lcm.subscribe(service::channel::kJoints, &Peer::on_joints, this);
    lcm.subscribe(service::channel::kImu, &Peer::on_imu, this);
  }
  void on_imu(const lcm::ReceiveBuffer*, const std::string&) { ++imu_msgs; }
  void on_joints(const lcm::ReceiveBuffer* rb, const std::string&) {
    reflex::joints_t j;
    REQUIRE(j.decode(rb->data, 0, static_cast<int>(rb->data_size)) >= 0);
    seqs.push_back(j.seq);
    utimes.push_back(j.utime);
    q.emplace_back(j.q_a_rad[0], j.q_a_rad[1], j.q_a_rad[2]);
    if (silent_from >= 0 && j.seq >= silent_from) return;
    if (stale_first && j.seq >= 1) {
      safety_cmd_t old{};
      old.seq = old.answers_seq = j.seq - 1;
      lcm.publish(service::channel::kSafety, &old);
    }
    if (j.seq == out_of_turn_at) {
      safety_cmd_t stop{};
      stop.mode = safety_cmd_t::STOP;
      stop.latched = true;
      stop.reason = "deadline (test)";
      stop.seq = stop.answers_seq = j.seq - 1;
      lcm.publish(service::channel::kSafety, &stop);
    }
    safety_cmd_t c{};
    if (at >= 0 && (only_at ? j.seq == at : j.seq >= at)) c = cmd_at;
    c.seq = j.seq;
    c.answers_seq = j.seq;
    c.utime = j.utime;
    lcm.publish(service::channel::kSafety, &c);
  }
};

robot::LoopOptions options(const std::vector<std::string>& sets) {
  robot::LoopOptions o;
  o.scenario = robot::load_scenario(repo("config/scenarios/platform_collision.yaml"), sets);
  o.robot = config::load_robot(repo("config/robots/imes_bench.yaml"));
  o.lockstep = true;
  o.program = "test_robot_loop";
  return o;
}

safety_cmd_t command(std::int8_t mode, Vec3 dir = Vec3::Zero(), Vec3 dist = Vec3::Zero()) {
  safety_cmd_t c{};
  c.mode = mode;
  c.reason = "test";
  for (int i = 0; i < 3; ++i) {
    c.direction[i] = dir[i];
    c.distance[i] = dist[i];
  }
  c.latched = mode != safety_cmd_t::RUN;
  return c;
}

}  // namespace

TEST_CASE("robot loop tracks the scenario on a rigid model, every sample answered", "[robot]") {
  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  const robot::LoopOptions o = options({});
  RigidBackend be(o.robot);
  Peer peer(lcm);
  robot::RobotLoop loop(o, be, lcm);
  REQUIRE(be.started_);
  REQUIRE(loop.run() == 0);
  // 1.2 s at 1 ms: 1200 samples, seq 0..1199, utime k * 1000 us.
  REQUIRE(peer.seqs.size() == 1200);
  CHECK(peer.seqs.back() == 1199);
  CHECK(peer.utimes[1] - peer.utimes[0] == 1000);
  CHECK(peer.utimes.back() == 1199000);
  CHECK(peer.imu_msgs == 1200);
  CHECK(loop.counter("samples") == 1200);
  CHECK(loop.counter("safety_cmds") == 1200);
  CHECK(loop.counter("missing_answers") == 0);
  CHECK(loop.counter("late_answers") == 0);
  CHECK(loop.counter("watchdog_stops") == 0);
  CHECK(be.quick_stops == 0);
  // The p2p move ends at its last waypoint (0.11 m, 0.1905 m, 0) and rests there.
  CHECK(std::abs(be.x()[0] - 0.11) < 2e-4);
  CHECK(std::abs(be.x()[1] - 0.1905) < 2e-4);
  CHECK(be.xd().head<2>().norm() < 1e-3);
  CHECK(loop.status().state() == +status_t::STOPPED);  // the run ended
}

TEST_CASE("STOP brakes at reaction.max_decel to rest: v^2 / (2 a) of travel", "[robot]") {
  lcm::LCM lcm("memq://");
  const robot::LoopOptions o = options({});
  RigidBackend be(o.robot);
  Peer peer(lcm);
  peer.at = 500;  // cruising at 0.45 m/s
  peer.cmd_at = command(safety_cmd_t::STOP);
  robot::RobotLoop loop(o, be, lcm);
  REQUIRE(loop.run() == 0);
  CHECK(loop.motion().phase() == robot::Motion::Phase::kHold);
  CHECK(loop.motion().mode() == robot::MotionMode::kStop);
  CHECK(loop.status().state() == +status_t::STOPPED);
  CHECK(loop.status().msg().detail.find("STOP by safety (answers seq 500)") != std::string::npos);
  CHECK(be.quick_stops == 0);  // a controlled brake, not a hard stop
  // Travel from the stop's sample (the command acts from sample 501) to rest.
  const Vec3 target(0.11, 0.1905, 0.0);
  const double v = 0.45, a = o.scenario.reaction.max_decel_mps2;
  // The plant at sample 501 from the recorded joint angles: forward kinematics.
  core::Model model(o.robot);
  Vec3 x501 = be.x();  // seed: within millimetres
  REQUIRE(model.forward_kinematics(peer.q[501], x501) == core::FkStatus::kConverged);
  const double travel = (be.x() - x501).head<2>().norm();
  CHECK(travel == Approx(v * v / (2 * a)).margin(0.5e-3));  // 5.06 mm
  CHECK((be.x() - target).head<2>().norm() > 0.01);       // stopped well short of the target
  CHECK(be.xd().head<2>().norm() < 1e-3);
}

TEST_CASE("robot-side watchdog in sample time: a silent safety stops the robot hard", "[robot]") {
  // Period 1 ms and 2 ms: the 10 ms watchdog is 10 or 5 samples after the last valid answer.
  const double T = GENERATE(0.001, 0.002);
  lcm::LCM lcm("memq://");
  const robot::LoopOptions o = options({"sample_period_s=" + std::to_string(T),
                                                 // the sim keys are checked for every backend: a
                                                 // loop-closure time constant of >= 2 steps
                                                 "sim.substeps=" + std::to_string(std::lround(4 * T / 1e-3))});
  RigidBackend be(o.robot);
  Peer peer(lcm);
  const std::int64_t silent = std::llround(0.4 / T);  // last answer: sample silent - 1
  peer.silent_from = silent;
  robot::RobotLoop loop(o, be, lcm);
  REQUIRE(loop.run() == 0);
  while (lcm.handleTimeout(0) > 0) {
  }
  const std::int64_t n = std::llround(1.2 / T);
  REQUIRE(static_cast<std::int64_t>(peer.seqs.size()) == n);
  CHECK(peer.utimes[1] - peer.utimes[0] == std::llround(T * 1e6));
  CHECK(loop.counter("watchdog_stops") == 1);
  CHECK(loop.counter("missing_answers") == n - silent);
  CHECK(be.quick_stops == 1);
  // t_{k+1} - t_{silent-1} > 10 ms first at k + 1 = silent - 1 + 10 ms / T + 1.
  CHECK(be.quick_stop_k == silent - 1 + std::llround(0.010 / T));
  CHECK(be.quick_stop_reason.find("watchdog: no valid safety command for 10 ms") != std::string::npos);
  CHECK(loop.motion().mode() == robot::MotionMode::kWatchdog);
  CHECK(loop.motion().phase() == robot::Motion::Phase::kHold);
  CHECK(be.xd().head<2>().norm() < 1e-3);
}

TEST_CASE("a rejected safety command stops hard and reports FAULT, RUN resumes as in the bridge",
          "[robot]") {
  lcm::LCM lcm("memq://");
  const robot::LoopOptions o = options({});
  RigidBackend be(o.robot);
  Peer peer(lcm);
  peer.at = 300;  // a RETRACT with |direction| = 2 answers sample 300 only
  peer.cmd_at = command(safety_cmd_t::RETRACT, Vec3(2.0, 0.0, 0.0), Vec3(0.01, 0.0, 0.0));
  peer.only_at = true;
  robot::RobotLoop loop(o, be, lcm);
  REQUIRE(loop.run() == 0);
  CHECK(loop.counter("rejected_cmds") == 1);
  CHECK(loop.counter("watchdog_stops") == 0);  // RUN answers keep coming
  CHECK(be.quick_stops == 1);
  CHECK(be.quick_stop_k == 300);
  CHECK(be.quick_stop_reason ==
        "rejected safety command (seq 300, answers 300): direction is not a unit vector; stopping");
  // Braked to rest, then RUN resumed: back to the start, the move again, at the target at the end?
  // Not within 1.2 s: it is somewhere on the way, moving slowly or at rest, never at the target.
  CHECK((be.x() - Vec3(0.11, 0.1905, 0.0)).head<2>().norm() > 0.01);
}

TEST_CASE("a backend fault latches: FAULT naming the reason, quick stop, RUN no longer moves it",
          "[robot]") {
  lcm::LCM lcm("memq://");
  const robot::LoopOptions o = options({});
  RigidBackend be(o.robot);
  be.fault_at_ = 600;
  Peer peer(lcm);  // keeps answering RUN
  robot::RobotLoop loop(o, be, lcm);
  REQUIRE(loop.run() == 0);
  CHECK(loop.counter("backend_faults") == 1);
  CHECK(be.quick_stops == 1);
  CHECK(be.quick_stop_k == 600);
  CHECK(loop.status().state() == +status_t::FAULT);
  CHECK(loop.status().msg().detail.find("backend rigid fault at sample 600: drive 2: overcurrent (test)") !=
        std::string::npos);
  CHECK(loop.motion().phase() == robot::Motion::Phase::kHold);
  CHECK(loop.motion().mode() == robot::MotionMode::kFault);
  CHECK(be.xd().head<2>().norm() < 1e-3);
}

TEST_CASE("realtime: one sample per period on the absolute clock", "[robot][timing]") {
  // 0.3 s at 2 ms: 150 samples in ~0.3 s of wall time (the loop sleeps to absolute deadlines).
  lcm::LCM lcm("memq://");
  robot::LoopOptions o = options({"sample_period_s=0.002", "sim.substeps=8", "duration_s=0.3"});
  o.lockstep = false;
  RigidBackend be(o.robot);
  Peer peer(lcm);
  robot::RobotLoop loop(o, be, lcm);
  const std::int64_t t0 = service::mono_us();
  REQUIRE(loop.run() == 0);
  const double wall_s = (service::mono_us() - t0) * 1e-6;
  CHECK(peer.seqs.size() == 150);
  CHECK(wall_s > 0.299);
  CHECK(wall_s < 0.6);  // loaded machine: generous, but a free-running loop would take ~0.01 s
}

TEST_CASE("answers: a stale one is late, a latched STOP out of turn is obeyed", "[robot]") {
  // Lockstep at 1 ms and realtime at 2 ms: the same bookkeeping.
  const bool lockstep = GENERATE(true, false);
  lcm::LCM lcm("memq://");
  robot::LoopOptions o = lockstep ? options({"duration_s=0.8"})
                                  : options({"sample_period_s=0.002", "sim.substeps=8", "duration_s=0.8"});
  o.lockstep = lockstep;
  const std::int64_t n = lockstep ? 800 : 400, k_stop = n / 2;  // cruising at 0.45 m/s
  RigidBackend be(o.robot);
  Peer peer(lcm);
  peer.stale_first = true;
  peer.out_of_turn_at = k_stop;
  peer.at = k_stop;  // from then on STOP answers in turn
  peer.cmd_at = command(safety_cmd_t::STOP);
  robot::RobotLoop loop(o, be, lcm);
  REQUIRE(loop.run() == 0);
  CHECK(loop.counter("samples") == n);
  CHECK(loop.counter("late_answers") == n - 1);  // every repeated answer to k - 1
  CHECK(loop.counter("latched_stops_out_of_turn") == 1);
  CHECK(loop.counter("missing_answers") == 0);
  CHECK(loop.counter("watchdog_stops") == 0);
  CHECK(loop.motion().mode() == robot::MotionMode::kStop);
  CHECK(loop.status().msg().detail.find("STOP by safety (answers seq " + std::to_string(k_stop - 1) + "): deadline (test)") !=
        std::string::npos);
  CHECK(be.xd().head<2>().norm() < 1e-3);
}

TEST_CASE("sample_period_s is validated: range and whole microseconds, key named", "[robot][config]") {
  const std::string f = repo("config/scenarios/platform_collision.yaml");
  CHECK(robot::load_scenario(f, {}).sample_period_s == 0.001);
  CHECK(robot::load_scenario(f, {"sample_period_s=0.0025", "sim.substeps=10"}).sample_period_s == 0.0025);
  CHECK_THROWS_WITH(robot::load_scenario(f, {"sample_period_s=0.0001"}),
                    Catch::Contains("sample_period_s") && Catch::Contains("[0.0005, 0.1]"));
  CHECK_THROWS_WITH(robot::load_scenario(f, {"sample_period_s=0.0010005"}),
                    Catch::Contains("sample_period_s") && Catch::Contains("whole number of microseconds"));
  // Keys in samples follow the period: an IMU delay must be whole samples, the watchdog >= one.
  CHECK_THROWS_WITH(robot::load_scenario(f, {"sample_period_s=0.002", "sim.substeps=8", "sim.imu.delay_ms=3"}),
                    Catch::Contains("delay_ms") && Catch::Contains("whole number of samples"));
  CHECK_THROWS_WITH(robot::load_scenario(f, {"sample_period_s=0.02", "sim.substeps=20", "sim.eq_timeconst_s=0.002", "watchdog_ms=10"}),
                    Catch::Contains("watchdog_ms"));
}

TEST_CASE("safety command validation", "[robot]") {
  robot::ReactionConfig rc;  // max_distance 0.2 m, 0.2 m, 0.5 rad
  safety_cmd_t c = command(safety_cmd_t::RETRACT, Vec3(1, 0, 0), Vec3(0.05, 0, 0));
  CHECK(robot::validate_safety_cmd(c, rc) == nullptr);
  c.distance[0] = 0.25;
  CHECK(std::string(robot::validate_safety_cmd(c, rc)) == "distance out of range");
  c = command(safety_cmd_t::RELEASE, Vec3(0.6, 0.6, 0), Vec3(0.01, 0.01, 0));  // |d| = 0.85
  CHECK(std::string(robot::validate_safety_cmd(c, rc)) == "direction is not a unit vector");
  c = command(safety_cmd_t::STOP);
  c.direction[2] = std::nan("");
  CHECK(std::string(robot::validate_safety_cmd(c, rc)) == "non-finite value");
  c = command(safety_cmd_t::STOP);
  c.mode = 7;
  CHECK(std::string(robot::validate_safety_cmd(c, rc)) == "unknown mode");
  CHECK(robot::validate_safety_cmd(command(safety_cmd_t::HOLD), rc) == nullptr);
}

TEST_CASE("the simulated IMU mounting has one place: the scenario's sim.imu", "[robot][config]") {
  // The true-robot file carries no imu: (the MJCF's IMU site is built from sim.imu) and loads.
  const core::RobotConfig sim = robot::load_true_robot(repo("config/robots/imes_bench_sim.yaml"));
  CHECK(sim.chains[1].l1_m == 0.58121);
  // The shipped scenarios name that mounting (IMU 1 of docs/testbench.md).
  const auto sc = robot::load_scenario(repo("config/scenarios/platform_collision.yaml"), {});
  CHECK(sc.sim.imu.position_m.z() == -0.097);
  CHECK(sc.sim.imu.euler_xyz_deg.x() == 2.8);
  // A robot file with imu: as the simulated robot (e.g. the services' imes_bench.yaml) is refused
  // with file, key and where the mounting goes, instead of the key being ignored.
  const std::string services_robot = repo("config/robots/imes_bench.yaml");
  CHECK(config::load_robot(services_robot).imu.position_m.z() == -0.097);  // the estimator's model keeps it
  CHECK_THROWS_WITH(robot::load_true_robot(services_robot),
                    Catch::StartsWith(services_robot + ": key 'imu': not used by the simulator") &&
                        Catch::Contains("sim.imu.position_m"));
}
