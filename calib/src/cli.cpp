#include "reflex/calib/cli.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "reflex/calib/dyn_ident.h"
#include "reflex/calib/excitation.h"
#include "reflex/calib/imu_calib.h"
#include "reflex/calib/log_data.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/core/imu_model.h"
#include "reflex/core/model.h"
#include "reflex/core/thresholds.h"
#include "detector_yaml.h"
#include "threshold_logs.h"
#include "reflex/service/runtime.h"
#include "reflex/wrench_t.hpp"

namespace reflex::calib {

namespace {

const char* kUsage =
    "reflex-calib: offline calibration from recorded LCM logs (Ceres).\n"
    "\n"
    "usage:\n"
    "  reflex-calib imu --log LOG --robot ROBOT.yaml --out IMU.yaml [--bias] [--time-offset]\n"
    "               [--robust] [--start S] [--duration S] [--cutoff HZ] [--quiet]\n"
    "      IMU mounting (E)p_S and intrinsic xyz Euler angles by paper eq. (10) from\n"
    "      REFLEX_JOINTS + REFLEX_IMU; writes `imu: {position_m, euler_xyz_deg}`. The height\n"
    "      p_z is not observable for the planar robot and is kept from ROBOT.yaml.\n"
    "      --bias: also fit gyro/accel bias; --time-offset: also fit the IMU delay;\n"
    "      --robust: Huber loss.\n"
    "  reflex-calib dynamics --log LOG --robot ROBOT.yaml --out DYN.yaml [--start S]\n"
    "               [--duration S] [--cutoff HZ] [--holdout F] [--torque-hold S]\n"
    "               [--free-platform-mass] [--signals encoders|truth] [--quiet]\n"
    "      theta1..5 and 12 friction values from an excitation log (REFLEX_JOINTS with tau_m);\n"
    "      writes `dynamics: {inertial, friction}`; the last F (0.25) of the log validates.\n"
    "      theta4 (platform mass) is not separable from mass at the link-2 tips and is kept\n"
    "      from ROBOT.yaml unless --free-platform-mass. --torque-hold S: the model at t_k\n"
    "      is compared with (1 - S) tau_k + S tau_(k-1) (0: torque measured at the stamp;\n"
    "      a command held over the next period acts about 0.5 later); --torque-hold auto:\n"
    "      S estimated from the log (best torque fit), reported. --signals truth (sim logs):\n"
    "      from REFLEX_TRUTH's state and applied torque instead, the model's error floor.\n"
    "  reflex-calib excitation --robot ROBOT.yaml --out EXC.yaml [--seed N] [--starts K]\n"
    "               [--iterations N] [--harmonics H] [--base-frequency HZ] [--duration S]\n"
    "               [--ramp S] [--amplitude X_M,Y_M,PHI_DEG] [--max-speed MPS] [--max-accel MPS2]\n"
    "               [--max-rate DPS] [--max-angacc DPS2] [--quiet]\n"
    "      optimised excitation for `dynamics`: Fourier coefficients of the task-space\n"
    "      trajectory minimising the condition number of the column-normalised regressor within\n"
    "      the task space, the singularity guards of ROBOT.yaml and the motion limits; starts\n"
    "      from the random series of seeds N.. (default 7, 4 starts); writes a scenario's\n"
    "      `trajectory:` block. Defaults: 6 harmonics of 0.5 Hz, 20 s, ramp 1 s, amplitude\n"
    "      0.16,0.16,24; limits 1.4 m/s, 14 m/s^2, 180 deg/s, 3000 deg/s^2.\n"
    "  reflex-calib imu-model --log LOG --robot ROBOT.yaml --out SIGNALS.csv\n"
    "      the IMU model of eqs. (8)-(9) (core::imu_output) on the simulator's logged platform\n"
    "      states (REFLEX_TRUTH x, xd, xdd) with the mounting `imu:` and the gravity\n"
    "      `dynamics.gravity_mps2` of ROBOT.yaml: one CSV row per state, utime_us, the specific\n"
    "      force f_S [m/s^2] and the angular rate omega_S [rad/s] in the sensor frame S (what\n"
    "      `reflex report --calib-log` plots against the measured IMU).\n"
    "  reflex-calib thresholds --log LOG[,LOG..] [--factor 2] [--skip-s 0.2]\n"
    "               [--config DETECTOR.yaml] [--out FILE] [--json FILE]\n"
    "      per-method thresholds from contact-free logs' REFLEX_WRENCH (paper V-C): factor x\n"
    "      the largest |estimate| per axis, the first S s of sample time of each log left out;\n"
    "      --out writes a complete detector config: --config's (default config/detector.yaml)\n"
    "      with the new thresholds, every other key kept; --json: max |estimate|, thresholds\n"
    "      and samples per method of every method in the logs (what the Python tools read).\n"
    "      The one derivation: `reflex scenario suite` and `reflex campaign` run this.\n"
    "\n"
    "\n"
    "Logs are read through service::LogReader: a missing, empty, cut, corrupt or non-LCM log is\n"
    "refused with the byte offset; --allow-truncated (imu, dynamics, imu-model, thresholds) reads a log cut\n"
    "in its last event (a recording killed at the end) up to it, with a warning.\n"
    "Exit status 0 on success; 1 if the input cannot be calibrated (bad log, missing channel, too\n"
    "short, not exciting enough, unwritable output; no output file is written); 2 on usage errors.\n";

struct Args {
  std::string cmd, log, robot, out;
  bool bias = false, time_offset = false, robust = false, quiet = false;
  bool allow_truncated = false;  // a log cut in its last event is read up to it
  bool free_platform_mass = false;
  bool truth = false;  // dynamics --signals truth
  double torque_hold = 0.0;
  double start_s = 0.0, duration_s = 0.0, cutoff_hz = 30.0, holdout = 0.25, factor = 2.0;
  // thresholds
  double skip_s = core::kThresholdSkipS;
  std::string config, json;
  // excitation
  std::int64_t seed = 7;
  int starts = 4, iterations = 150, harmonics = 6;
  double base_frequency_hz = 0.5, exc_duration_s = 20.0, ramp_s = 1.0;
  core::Vec3 amplitude{0.16, 0.16, 24.0};  // [m, m, deg]
  double max_speed = 1.4, max_accel = 14.0, max_rate_dps = 180.0, max_angacc_dps2 = 3000.0;
};

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

double to_number(const std::string& flag, const std::string& v) {
  try {
    std::size_t pos = 0;
    const double d = std::stod(v, &pos);
    if (pos != v.size() || !std::isfinite(d)) throw std::invalid_argument(v);
    return d;
  } catch (const std::exception&) {
    throw UsageError(flag + ": expected a number, got '" + v + "'");
  }
}

Args parse(int argc, const char* const* argv) {
  Args a;
  if (argc < 2) throw UsageError("missing subcommand (imu, dynamics, excitation, imu-model or thresholds)");
  a.cmd = argv[1];
  const std::map<std::string, std::set<std::string>> allowed = {
      {"imu",
       {"--log", "--robot", "--out", "--bias", "--time-offset", "--robust", "--start",
        "--duration", "--cutoff", "--quiet", "--allow-truncated"}},
      {"dynamics",
       {"--log", "--robot", "--out", "--start", "--duration", "--cutoff", "--holdout",
        "--torque-hold", "--free-platform-mass", "--signals", "--quiet", "--allow-truncated"}},
      {"excitation",
       {"--robot", "--out", "--seed", "--starts", "--iterations", "--harmonics",
        "--base-frequency", "--duration", "--ramp", "--amplitude", "--max-speed", "--max-accel",
        "--max-rate", "--max-angacc", "--quiet"}},
      {"imu-model", {"--log", "--robot", "--out", "--quiet", "--allow-truncated"}},
      {"thresholds",
       {"--log", "--out", "--factor", "--skip-s", "--config", "--json", "--quiet", "--allow-truncated"}}};
  auto integer = [](const std::string& flag, const std::string& v, long lo, long hi) {
    const double d = to_number(flag, v);
    if (d != std::floor(d) || d < lo || d > hi)
      throw UsageError(flag + ": expected an integer in [" + std::to_string(lo) + ", " +
                       std::to_string(hi) + "], got '" + v + "'");
    return static_cast<long>(d);
  };
  const auto it = allowed.find(a.cmd);
  if (it == allowed.end()) throw UsageError("unknown subcommand '" + a.cmd + "'");
  for (int i = 2; i < argc; ++i) {
    const std::string f = argv[i];
    if (!it->second.count(f)) throw UsageError(a.cmd + ": unknown flag '" + f + "'");
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError(f + ": missing value");
      return argv[++i];
    };
    if (f == "--log") a.log = value();
    else if (f == "--robot") a.robot = value();
    else if (f == "--out") a.out = value();
    else if (f == "--bias") a.bias = true;
    else if (f == "--time-offset") a.time_offset = true;
    else if (f == "--robust") a.robust = true;
    else if (f == "--quiet") a.quiet = true;
    else if (f == "--allow-truncated") a.allow_truncated = true;
    else if (f == "--free-platform-mass") a.free_platform_mass = true;
    else if (f == "--torque-hold") {
      const std::string v = value();
      a.torque_hold = v == "auto" ? -1.0 : to_number(f, v);
    }
    else if (f == "--signals") {
      const std::string v = value();
      if (v != "encoders" && v != "truth")
        throw UsageError(f + ": expected 'encoders' or 'truth', got '" + v + "'");
      a.truth = v == "truth";
    }
    else if (f == "--start") a.start_s = to_number(f, value());
    else if (f == "--duration" && a.cmd == "excitation") a.exc_duration_s = to_number(f, value());
    else if (f == "--duration") a.duration_s = to_number(f, value());
    else if (f == "--cutoff") a.cutoff_hz = to_number(f, value());
    else if (f == "--holdout") a.holdout = to_number(f, value());
    else if (f == "--factor") a.factor = to_number(f, value());
    else if (f == "--skip-s") a.skip_s = to_number(f, value());
    else if (f == "--config") a.config = value();
    else if (f == "--json") a.json = value();
    else if (f == "--seed") a.seed = integer(f, value(), 0, 1L << 40);
    else if (f == "--starts") a.starts = static_cast<int>(integer(f, value(), 1, 100));
    else if (f == "--iterations") a.iterations = static_cast<int>(integer(f, value(), 1, 10000));
    else if (f == "--harmonics") a.harmonics = static_cast<int>(integer(f, value(), 1, 20));
    else if (f == "--base-frequency") a.base_frequency_hz = to_number(f, value());
    else if (f == "--ramp") a.ramp_s = to_number(f, value());
    else if (f == "--max-speed") a.max_speed = to_number(f, value());
    else if (f == "--max-accel") a.max_accel = to_number(f, value());
    else if (f == "--max-rate") a.max_rate_dps = to_number(f, value());
    else if (f == "--max-angacc") a.max_angacc_dps2 = to_number(f, value());
    else if (f == "--amplitude") {
      const std::string v = value();
      std::vector<double> xs;
      std::stringstream ss(v);
      for (std::string item; std::getline(ss, item, ',');) xs.push_back(to_number(f, item));
      if (xs.size() != 3 || *std::min_element(xs.begin(), xs.end()) <= 0.0)
        throw UsageError(f + ": expected three positive numbers X_M,Y_M,PHI_DEG, got '" + v + "'");
      a.amplitude = core::Vec3(xs[0], xs[1], xs[2]);
    }
  }
  if (a.cmd == "excitation") {
    if (a.out.empty()) throw UsageError(a.cmd + ": --out FILE is required");
    if (a.robot.empty()) throw UsageError(a.cmd + ": --robot ROBOT.yaml is required");
    if (!(a.base_frequency_hz > 0.0 && a.base_frequency_hz <= 10.0))
      throw UsageError("--base-frequency must lie in (0, 10] Hz");
    if (!(a.ramp_s > 0.0) || !(a.exc_duration_s > 2.0 * a.ramp_s))
      throw UsageError("--ramp must be > 0 and --duration > 2 ramps");
    if (!(a.max_speed > 0 && a.max_accel > 0 && a.max_rate_dps > 0 && a.max_angacc_dps2 > 0))
      throw UsageError("--max-speed/--max-accel/--max-rate/--max-angacc must be > 0");
    return a;
  }
  if (a.log.empty()) throw UsageError(a.cmd + ": --log LOG is required");
  if (a.cmd == "thresholds" && a.out.empty() && a.json.empty())
    throw UsageError(a.cmd + ": --out FILE or --json FILE is required");
  if (a.cmd != "thresholds" && a.out.empty()) throw UsageError(a.cmd + ": --out FILE is required");
  if (!(a.skip_s >= 0.0 && a.skip_s <= 1e4)) throw UsageError("--skip-s must lie in [0, 1e4] s");
  if (a.cmd != "thresholds" && a.robot.empty())
    throw UsageError(a.cmd + ": --robot ROBOT.yaml is required");
  if (a.start_s < 0 || a.duration_s < 0) throw UsageError("--start/--duration must be >= 0");
  if (!(a.holdout > 0.0 && a.holdout < 0.9)) throw UsageError("--holdout must lie in (0, 0.9)");
  if (!(a.torque_hold == -1.0 || (a.torque_hold >= 0.0 && a.torque_hold <= 1.0)))
    throw UsageError("--torque-hold must be 'auto' or lie in [0, 1] samples");
  if (!(a.factor > 0.0)) throw UsageError("--factor must be > 0");
  return a;
}

// Fail before the (long) computation if the output cannot be written: the folder must exist and
// be writable. The final write is still atomic (write_file_atomic).
void check_writable(const std::string& path) {
  const auto slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  if (::access(dir.c_str(), W_OK) != 0)
    throw CalibError("output '" + path + "' cannot be written: folder '" + dir +
                     "' does not exist or is not writable");
}

void warn_truncated(const std::string& truncated, std::ostream& out) {
  if (!truncated.empty())
    out << "reflex-calib: warning: " << truncated << "; calibrating from the events before it\n";
}

std::string header(const Args& a) {
  return "# reflex-calib " + a.cmd + " from log " + a.log + "\n";
}

int run_imu(const Args& a, std::ostream& out) {
  const core::RobotConfig cfg = config::load_robot(a.robot);
  const core::Model model(cfg);
  LogData log = read_log(a.log, a.allow_truncated);
  warn_truncated(log.truncated, out);
  crop_log(log, a.start_s, a.duration_s);
  ImuCalibOptions opt;
  opt.trajectory.cutoff_hz = a.cutoff_hz;
  opt.estimate_bias = a.bias;
  opt.estimate_time_offset = a.time_offset;
  opt.robust = a.robust;
  if (!a.quiet)
    out << "reflex-calib imu: " << log.joints.size() << " joint and " << log.imu.size()
        << " IMU samples (" << log.n_malformed << " malformed skipped); start from p = ["
        << cfg.imu.position_m.transpose() << "] m, euler = [" << cfg.imu.euler_xyz_deg.transpose()
        << "] deg\n";
  const ImuCalibResult r = calibrate_imu(model, log, cfg.imu, opt, a.quiet ? nullptr : &out);
  print_report(r, opt, out);
  std::ostringstream extra;
  extra << header(a);
  if (a.bias)
    extra << "# gyro bias [rad/s] " << r.gyro_bias_radps.transpose() << "; accel bias [m/s^2] "
          << r.accel_bias_mps2.transpose() << " (not part of the robot file)\n";
  if (a.time_offset)
    extra << "# IMU time offset " << r.time_offset_s * 1e3 << " ms (not part of the robot file)\n";
  config::write_file_atomic(a.out, extra.str() + config::imu_yaml(r.mounting));
  out << "wrote " << a.out << "\n";
  return 0;
}

int run_dynamics(const Args& a, std::ostream& out) {
  const core::RobotConfig cfg = config::load_robot(a.robot);
  const core::Model model(cfg);
  LogData log = read_log(a.log, a.allow_truncated);
  warn_truncated(log.truncated, out);
  crop_log(log, a.start_s, a.duration_s);
  DynIdentOptions opt;
  opt.trajectory.cutoff_hz = a.cutoff_hz;
  opt.holdout_fraction = a.holdout;
  opt.torque_hold_shift = a.torque_hold;
  opt.fix_platform_mass = !a.free_platform_mass;
  opt.from_truth = a.truth;
  if (!a.quiet)
    out << "reflex-calib dynamics: " << log.joints.size() << " joint samples ("
        << log.n_malformed << " malformed skipped)\n";
  const DynIdentResult r =
      a.torque_hold < 0.0 ? identify_dynamics_estimating_hold(model, log, opt, a.quiet ? nullptr : &out)
                          : identify_dynamics(model, log, opt, a.quiet ? nullptr : &out);
  print_report(r, out);
  config::write_file_atomic(a.out, header(a) + config::dynamics_yaml(r.dynamics));
  out << "wrote " << a.out << "\n";
  return 0;
}

int run_excitation(const Args& a, std::ostream& out) {
  const core::RobotConfig cfg = config::load_robot(a.robot);
  const core::Model model(cfg);
  ExcitationOptions opt;
  opt.fourier.center = cfg.home_x;
  opt.fourier.amplitude =
      core::Vec3(a.amplitude[0], a.amplitude[1], a.amplitude[2] * core::kDegToRad);
  opt.fourier.base_frequency_hz = a.base_frequency_hz;
  opt.fourier.harmonics = a.harmonics;
  opt.fourier.duration_s = a.exc_duration_s;
  opt.fourier.ramp_s = a.ramp_s;
  opt.fourier.seed = static_cast<std::uint64_t>(a.seed);
  opt.limits.max_speed_mps = a.max_speed;
  opt.limits.max_accel_mps2 = a.max_accel;
  opt.limits.max_rate_radps = a.max_rate_dps * core::kDegToRad;
  opt.limits.max_angacc_radps2 = a.max_angacc_dps2 * core::kDegToRad;
  opt.starts = a.starts;
  opt.max_iterations = a.iterations;
  if (!a.quiet)
    out << "reflex-calib excitation: " << a.harmonics << " harmonics of " << a.base_frequency_hz
        << " Hz, " << a.exc_duration_s << " s, " << a.starts << " start(s) from seed " << a.seed
        << std::endl;
  const ExcitationResult r = optimise_excitation(model, opt, a.quiet ? nullptr : &out);
  print_report(r, out);
  std::ostringstream text;
  text << "# reflex-calib excitation --robot " << a.robot << " --seed " << a.seed << " --starts "
       << a.starts << ": condition number (columns normalised, identification part) "
       << std::setprecision(4) << r.start.condition_scaled << " (random, seed " << a.seed
       << ") -> " << r.optimised.condition_scaled << "\n";
  config::write_file_atomic(a.out, text.str() + excitation_yaml(r, opt.limits));
  out << "wrote " << a.out << "\n";
  return 0;
}

// The report's "modelled" IMU signals come from here, so that the project has one IMU model
// (core::imu_output, also the EKF's and the calibration's): evaluated on the true states with the
// robot file's mounting and gravity, no bias (the figure compares mountings).
int run_imu_model(const Args& a, std::ostream& out) {
  const core::RobotConfig cfg = config::load_robot(a.robot);
  LogData log = read_log(a.log, a.allow_truncated);
  warn_truncated(log.truncated, out);
  if (log.truth.empty())
    throw CalibError("log '" + a.log + "' has no " + std::string(kTruthChannel) +
                     " samples (truth_t): the modelled IMU signals need the simulator's platform "
                     "states");
  const core::Vec3 euler_rad = cfg.imu.euler_xyz_deg * core::kDegToRad;
  std::ostringstream csv;
  csv << "utime_us,f_x_mps2,f_y_mps2,f_z_mps2,omega_x_radps,omega_y_radps,omega_z_radps\n"
      << std::setprecision(17);
  for (const TruthSample& s : log.truth) {
    core::Vec3 omega_S, f_S;
    core::imu_output<double>(s.x, s.xd, s.xdd, cfg.imu.position_m, euler_rad,
                             cfg.dynamics.gravity_mps2, omega_S, f_S);
    csv << s.utime << ',' << f_S[0] << ',' << f_S[1] << ',' << f_S[2] << ',' << omega_S[0] << ','
        << omega_S[1] << ',' << omega_S[2] << '\n';
  }
  config::write_file_atomic(a.out, csv.str());
  if (!a.quiet)
    out << "reflex-calib imu-model: " << log.truth.size() << " states, imu p = ["
        << cfg.imu.position_m.transpose() << "] m, euler = [" << cfg.imu.euler_xyz_deg.transpose()
        << "] deg, g = [" << cfg.dynamics.gravity_mps2.transpose() << "] m/s^2\n";
  out << "wrote " << a.out << "\n";
  return 0;
}

int run_thresholds(const Args& a, std::ostream& out) {
  // The derivation is detector::derive_thresholds (services/detector/threshold_logs.h): this is
  // its program.
  detector::ThresholdLogOptions opt;
  opt.factor = a.factor;
  opt.skip_s = a.skip_s;
  opt.allow_truncated = a.allow_truncated;
  core::DetectorConfig base;
  if (!a.out.empty())  // the config the thresholds go into: read (and refused) before the logs
    base = detector::load_detector_config(
        service::resolve_path(a.config.empty() ? std::string("config/detector.yaml") : a.config,
                              REFLEX_SOURCE_DIR));
  detector::ThresholdLogResult r;
  try {
    r = detector::derive_thresholds(detector::split_logs(a.log), opt);
  } catch (const detector::ThresholdLogError& e) {
    using Stage = detector::ThresholdLogError::Stage;  // worded as for_each_event (log_data.cpp)
    if (e.stage == Stage::kOpen) throw CalibError(std::string("cannot open LCM log ") + e.what());
    if (e.stage == Stage::kRead)
      throw CalibError(std::string("bad LCM log ") + e.what() +
                       (a.allow_truncated ? "" : " (--allow-truncated reads the complete events of a cut log)"));
    throw CalibError(e.what());
  }
  for (const auto& t : r.truncated) warn_truncated(t, out);
  std::ostringstream note;
  note << "thresholds derived by `reflex-calib thresholds` from " << a.log << "\n"
       << "(" << r.used << " REFLEX_WRENCH samples after skipping the first " << a.skip_s
       << " s of each log; factor " << a.factor << " times the largest |estimate| per axis, paper V-C)";
  std::string yaml;
  if (!a.out.empty()) {
    try {
      yaml = core::detector_config_yaml(detector::merge_thresholds(base, r, a.log), note.str());
    } catch (const detector::ThresholdLogError& e) {
      throw CalibError(e.what());
    }
  }
  if (!a.quiet) {
    char line[160];
    std::snprintf(line, sizeof line, "%-16s %12s %12s %12s   %10s %10s %10s\n", "method", "max|fx| N",
                  "max|fy| N", "max|mz| Nm", "thr fx", "thr fy", "thr mz");
    out << line;
    for (const auto& [n, m] : r.max_abs) {
      const core::Vec3& t = r.thresholds.at(n);
      std::snprintf(line, sizeof line, "%-16s %12.4g %12.4g %12.4g   %10.4g %10.4g %10.4g\n", n.c_str(), m[0],
                    m[1], m[2], t[0], t[1], t[2]);
      out << line;
    }
    out << "from " << r.used << " REFLEX_WRENCH samples (" << r.skipped << " in the start-up skips, "
        << r.undecodable << " malformed, " << r.non_finite << " non-finite estimates left out)\n";
  }
  if (!a.json.empty()) {
    config::write_file_atomic(a.json, detector::threshold_json(r, opt));
    out << "wrote " << a.json << "\n";
  }
  if (!a.out.empty()) {
    config::write_file_atomic(a.out, yaml);
    out << "wrote " << a.out << "\n";
  }
  return 0;
}

}  // namespace

int run_cli(int argc, const char* const* argv, std::ostream& out, std::ostream& err) {
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--help" || std::string(argv[i]) == "-h") {
      out << kUsage;
      return 0;
    } else if (std::string(argv[i]) == "--version") {
      out << "reflex-calib " << reflex::service::version_string() << "\n";
      return 0;
    }
  Args a;
  try {
    a = parse(argc, argv);
  } catch (const UsageError& e) {
    err << "reflex-calib: " << e.what() << "\n\n" << kUsage;
    return 2;
  }
  try {
    if (!a.out.empty()) check_writable(a.out);
    if (!a.json.empty()) check_writable(a.json);
    if (a.cmd == "imu") return run_imu(a, out);
    if (a.cmd == "dynamics") return run_dynamics(a, out);
    if (a.cmd == "excitation") return run_excitation(a, out);
    if (a.cmd == "imu-model") return run_imu_model(a, out);
    return run_thresholds(a, out);
  } catch (const CalibError& e) {
    err << "reflex-calib " << a.cmd << ": " << e.what() << "; no output written\n";
  } catch (const config::ConfigError& e) {
    err << "reflex-calib " << a.cmd << ": " << e.what() << "; no output written\n";
  } catch (const std::exception& e) {
    err << "reflex-calib " << a.cmd << ": error: " << e.what() << "; no output written\n";
  }
  return 1;
}

}  // namespace reflex::calib
