// MuJoCo 2.2 model of the 3-RRR bench, generated from the robot description (so the two cannot
// drift), and one simulation step per sample (the scenario's sample_period_s) with the bench's
// ground truth.
//
// Tree: chain i link 1 (hinge q_i1 at A_i) -> link 2 (hinge q_i2 at B_i); with a compliant drive
// train (DriveConfig::stiffness_Nm_per_rad > 0) a rotor body (hinge m_i at A_i) carries link 1,
// whose hinge q_i1 is then the coupling's deflection. The platform is a child
// of chain 1's link 2 (hinge q_13 at C_1); chains 2 and 3 close their loops with `connect`
// equality constraints at C_2, C_3. The XML is written in the assembled configuration at x_ref
// with joint `ref` = the IK angles there, so qpos holds the joint angles of model.h's convention.
// Contacts with the obstacle are computed in the plane by the bridge (spring-damper in N/m) and
// applied with mj_applyFT; MuJoCo's own collision detection is off for every geom.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "reflex/core/model.h"
#include "sample_clock.h"
#include "scenario.h"

struct mjModel_;
struct mjData_;
using mjtNum_ = double;  // MuJoCo's mjtNum (double builds)

namespace reflex::bridge {

// The scenario types, the executor and the sample loop live in reflex::robot (services/robot,
// MuJoCo-free); their names stay valid as reflex::bridge::... for code written against the bridge.
using namespace reflex::robot;

// [m] penetration at which the Hunt-Crossley force equals stiffness_N_per_m x penetration.
constexpr double kHcReferencePenetration_m = 1e-3;
// [N] contact normal force of the law in `o` at penetration pen_m > 0 and penetration rate
// pen_rate_mps (> 0: approaching); never negative (the obstacle does not pull).
double contact_normal_force(const ObstacleConfig& o, double pen_m, double pen_rate_mps);

// [N] force of the elbow bearing on link 2 (ClearanceConfig) at the hinge's offset r_m from its
// nominal place and offset rate v_mps (both in link 1's frame): zero within the play, beyond it
// a contact along the offset, -(k (|r| - play) + d r_dot) r/|r|, never pulling.
Vec2 clearance_force(const ClearanceConfig& c, const Vec2& r_m, const Vec2& v_mps);

// Robot bodies as contact candidates; the index is also the bit in SampleTruth::body_mask.
// 0 platform, 1 + 2 i + (j - 1) for chain i (0..2) link j (1..2).
constexpr int kNumBodies = 7;
const char* body_name(int body);  // "platform", "chain<i>_link<j>" (i, j from 1)
core::BodyRef body_ref(int body);

struct ContactInfo {
  int body = 0;
  Vec2 point_m = Vec2::Zero();  // [m] contact point on the body surface, world
  Vec2 force_N = Vec2::Zero();  // [N] force on the robot body, world
  double penetration_m = 0.0;   // [m]
};

struct SampleTruth {
  // Platform, world, at t_k; xdd is the instantaneous acceleration there (with tau_m, eq. 1).
  Vec3 x = Vec3::Zero(), xd = Vec3::Zero(), xdd = Vec3::Zero();
  Vec3 q_a = Vec3::Zero();     // [rad] true active joint angles at the motor (= link 1 when rigid)
  Vec3 qd_a = Vec3::Zero();    // [rad/s]
  Vec3 tau_m = Vec3::Zero();   // [Nm] motor torques of the current loop (without the ripple)
  // IMU sample k (noise-free): MuJoCo's accelerometer and gyro at the IMU site, averaged over
  // the sample period centred on t_k (trapezoid on the substeps of [t_k - T/2, t_k + T/2]).
  // The torque is held over each sample, so the acceleration jumps at every t_k and drifts
  // within the sample; an instantaneous reading at t_k would alias that 1 kHz ripple into the
  // baseband, where the sampled pose's second derivative sees its mean.
  Vec3 f_S = Vec3::Zero();     // [m/s^2]
  Vec3 omega_S = Vec3::Zero(); // [rad/s]
  Vec3 xdd_mean = Vec3::Zero(); // platform acceleration averaged over the IMU's window

  std::array<ContactInfo, kNumBodies> contacts{};
  int n_contacts = 0;
  std::uint32_t body_mask = 0;
  double contact_force_n = 0.0;  // [N] sum of force magnitudes
  // [N] largest contact_force_n of the substeps in the IMU window [t_k - T/2, t_k + T/2]: the
  // IMU sample of t_k already feels a contact that begins up to T/2 after t_k.
  double contact_force_window_n = 0.0;
  double loop_closure_err_m = 0.0;  // [m] largest loop-closure violation at the sample start
};

// Mean over [a, b] of the piecewise-linear signal through (t[j], y[j]), j = 0..n-1, t increasing,
// clipped to [t[0], t[n-1]]; false if nothing of [a, b] lies there (exposed for tests).
bool interval_mean(const double* t, const Vec3* y, int n, double a, double b, Vec3& out);

// MJCF text of the robot at the assembled pose x_ref (exposed for tests).
std::string make_mjcf(const core::RobotConfig& robot, const SimConfig& sim,
                      const ObstacleConfig& obstacle, const Vec3& x_ref,
                      double sample_period_s = robot::kDefaultSamplePeriod_s);

class Sim {
 public:
  // Throws std::runtime_error (start-up only) if the pose is unreachable or MuJoCo rejects the XML.
  // sample_period_s: T, the scenario's (the step is T / sim.substeps).
  Sim(const core::RobotConfig& robot, const SimConfig& sim, const ObstacleConfig& obstacle,
      const Vec3& x0, double sample_period_s = robot::kDefaultSamplePeriod_s);
  ~Sim();
  Sim(const Sim&) = delete;
  Sim& operator=(const Sim&) = delete;

  // Platform pose/velocity the robot's controller sees. Without elbow play: the true state
  // (chain 1's kinematics, exact). With play (ClearanceConfig) the joint angles no longer fix the
  // platform: then, as on the bench, the forward kinematics of the link-1 angles and J_qa_x^-1
  // times their rates (seeded with the true pose; the true pose if it does not converge).
  // true_platform_state: always the truth.
  void platform_state(Vec3& x, Vec3& xd) const;
  void true_platform_state(Vec3& x, Vec3& xd) const;
  // One sample with tau held: truth is the state at the start of the sample with the
  // accelerations, sensor readings and contact forces that tau produces there.
  void step(const Vec3& tau_m_Nm, SampleTruth& truth);
  // The same in two parts, so the substeps that the truth does not depend on can run while the
  // bridge waits for the safety answer: begin_sample fills truth (substeps up to t_k + T/2, the
  // end of the IMU window), finish_sample completes the sample (also done by the next
  // begin/step if forgotten).
  void begin_sample(const Vec3& tau_m_Nm, SampleTruth& truth);
  void finish_sample();
  double time_s() const;
  const std::string& xml() const { return xml_; }
  mjModel_* mj_model() const { return m_; }
  mjData_* mj_data() const { return d_; }
  // Elbow bearing of chain i (0..2) in the last substep (ClearanceConfig; zero without play):
  // the hinge's offset [m] in link 1's frame and the bearing's force on link 2 [N] there.
  Vec2 elbow_offset_m(int i) const { return elbow_r_[i]; }
  Vec2 elbow_force_N(int i) const { return elbow_f_[i]; }
  // [kg] the smallest effective mass of an elbow slide (1 / (M^-1)_jj, loop closures ignored:
  // a lower bound); 0 without play.
  double elbow_min_mass_kg() const { return elbow_mass_kg_; }

 private:
  struct Kin {
    std::array<double, 3> alpha{}, beta{}, alphad{}, betad{};
    std::array<double, 3> gamma{}, gammad{};  // link 2's outer half (= beta when rigid)
    std::array<Vec2, 3> B{}, C{};  // link 2's hinge (with the elbow offset), its distal joint
    std::array<Vec2, 3> B1{};      // link 1's end (= B without elbow play)
    std::array<Vec2, 3> Bd{};      // [m/s] velocity of B
    std::array<Vec2, 3> rw{}, rdw{};  // elbow offset and its rate relative to link 1, world axes
    Vec3 x, xd;
  };
  void kinematics(Kin& k) const;
  // Applies the obstacle's contact forces; returns the sum of their magnitudes [N].
  double contacts(const Kin& k, SampleTruth* truth, mjtNum_* target);
  struct Window {  // weighted sums over the IMU window of one sample
    Vec3 f_S = Vec3::Zero(), omega_S = Vec3::Zero(), xdd = Vec3::Zero();
    double weight = 0.0;
    double contact_max_n = 0.0;  // [N] largest contact force sum of its substeps
  };
  void substep(int s, const Vec3& tau, SampleTruth* truth);
  // The bridge's state-dependent joint forces (contacts, friction, couplings, elbow bearings; the
  // ripple too when with_ripple) of the current state into target; returns the contact sum [N].
  double joint_forces(const Kin& k, SampleTruth* truth, mjtNum_* target, bool with_ripple);
  // After the state's qacc and sensors are known: the platform acceleration, the IMU windows and
  // the truth of substep s.
  void record(int s, const Kin& k, double contact_n, SampleTruth* truth);
  static void passive_callback(const mjModel_* m, mjData_* d);  // mjcb_passive for RK4
  bool rk4_ = false;
  SampleTruth* rk_truth_ = nullptr;  // the first RK4 evaluation of a substep records the truth
  bool rk_first_ = false;
  Kin rk_k_{};
  double rk_contact_n_ = 0.0;
  double window_weight(int j) const;
  void close_window(SampleTruth& truth);
  void board_window(SampleTruth& truth);  // SimImuConfig::rate_hz > 0
  double loop_error() const;

  core::RobotConfig robot_;
  SimConfig sim_;
  double T_ = robot::kDefaultSamplePeriod_s;  // [s] sample period
  std::int64_t T_ns_ = 0;                     // [ns] the same (set from T_)
  ObstacleConfig obstacle_;
  core::Model model_;
  core::Workspace ws_;
  mutable core::Workspace ws_enc_;  // platform_state's forward kinematics of the encoders
  std::string xml_;
  mjModel_* m_ = nullptr;
  mjData_* d_ = nullptr;
  std::array<int, 3> jq1_{}, jq2_{};  // qpos/qvel addresses of q_i1, q_i2
  std::array<int, 3> jm_{-1, -1, -1};  // of the rotor hinge m_i (-1: rigid drive train)
  std::array<int, 3> jf_{-1, -1, -1};  // of link 2's bending hinge f_i (-1: rigid link)
  std::array<int, 3> link2b_id_{-1, -1, -1};  // body of link 2's outer half
  std::array<int, 3> jr_{-1, -1, -1};  // of the elbow slides r_ix (r_iy next; -1: no play)
  std::array<Vec2, 3> elbow_r_{}, elbow_f_{};
  double elbow_mass_kg_ = 0.0;
  // Link 1's angle (or rate, acceleration: pass qvel, qacc) of chain i: the rotor's plus the
  // coupling's deflection when the drive train is compliant.
  double link_angle(const double* q, int i) const { return q[jq1_[i]] + (jm_[i] >= 0 ? q[jm_[i]] : 0.0); }
  int motor_adr(int i) const { return jm_[i] >= 0 ? jm_[i] : jq1_[i]; }
  int jq13_ = 0;
  std::array<int, kNumBodies> body_id_{};
  int sens_acc_ = 0, sens_gyro_ = 0;
  bool tanh_coulomb_ = true;
  Vec3 tau_ = Vec3::Zero();
  Vec3 tau_cur_ = Vec3::Zero();  // [Nm] the drives' current-loop torque (DriveConfig)
  double drive_gain_ = 1.0;      // per-substep gain of the current loop
  int pending_ = 0;  // substeps of the current sample still to run
  Window win_cur_, win_next_;  // IMU window sums of the current and the next sample
  // The substeps' readings of the last few samples, for the IMU board's own windows.
  static constexpr int kHist = 64;
  std::array<double, kHist> h_t_{};               // [s] substep times, oldest first
  std::array<Vec3, kHist> h_f_{}, h_w_{}, h_xdd_{};
  std::array<double, kHist> h_contact_{};
  int h_n_ = 0;
  std::int64_t sample_k_ = -1;  // the sample begin_sample works on
};

}  // namespace reflex::bridge
