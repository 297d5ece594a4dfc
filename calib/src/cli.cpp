#include "reflex/calib/cli.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cmath>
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
#include "reflex/service/cli.h"
#include "detector_yaml.h"
#include "threshold_logs.h"
#include "reflex/service/runtime.h"
#include "reflex/wrench_t.hpp"

namespace reflex::calib {

namespace {

namespace cli = reflex::cli;

struct Command {
  const char* name;
  const char* synopsis;     // the flags, as the overview lists them
  const char* description;  // what it does (the overview and its --help)
};

const Command kCommands[] = {
    {"imu",
     "--log LOG --robot ROBOT.yaml --out IMU.yaml [--bias] [--time-offset]\n"
     "               [--robust] [--start S] [--duration S] [--cutoff HZ] [--quiet]",
     "IMU mounting (E)p_S and intrinsic xyz Euler angles by paper eq. (10) from\n"
     "REFLEX_JOINTS + REFLEX_IMU; writes `imu: {position_m, euler_xyz_deg}`. The height\n"
     "p_z is not observable for the planar robot and is kept from ROBOT.yaml.\n"
     "--bias: also fit gyro/accel bias; --time-offset: also fit the IMU delay;\n"
     "--robust: Huber loss."},
    {"dynamics",
     "--log LOG --robot ROBOT.yaml --out DYN.yaml [--start S]\n"
     "               [--duration S] [--cutoff HZ] [--holdout F] [--torque-hold S]\n"
     "               [--free-platform-mass] [--signals encoders|truth] [--quiet]",
     "theta1..5 and 12 friction values from an excitation log (REFLEX_JOINTS with tau_m);\n"
     "writes `dynamics: {inertial, friction}`; the last F (0.25) of the log validates.\n"
     "theta4 (platform mass) is not separable from mass at the link-2 tips and is kept\n"
     "from ROBOT.yaml unless --free-platform-mass. --torque-hold S: the model at t_k\n"
     "is compared with (1 - S) tau_k + S tau_(k-1) (0: torque measured at the stamp;\n"
     "a command held over the next period acts about 0.5 later); --torque-hold auto:\n"
     "S estimated from the log (best torque fit), reported. --signals truth (sim logs):\n"
     "from REFLEX_TRUTH's state and applied torque instead, the model's error floor."},
    {"excitation",
     "--robot ROBOT.yaml --out EXC.yaml [--seed N] [--starts K]\n"
     "               [--iterations N] [--harmonics H] [--base-frequency HZ] [--duration S]\n"
     "               [--ramp S] [--amplitude X_M,Y_M,PHI_DEG] [--max-speed MPS] [--max-accel MPS2]\n"
     "               [--max-rate DPS] [--max-angacc DPS2] [--quiet]",
     "optimised excitation for `dynamics`: Fourier coefficients of the task-space\n"
     "trajectory minimising the condition number of the column-normalised regressor within\n"
     "the task space, the singularity guards of ROBOT.yaml and the motion limits; starts\n"
     "from the random series of seeds N.. (default 7, 4 starts); writes a scenario's\n"
     "`trajectory:` block. Defaults: 6 harmonics of 0.5 Hz, 20 s, ramp 1 s, amplitude\n"
     "0.16,0.16,24; limits 1.4 m/s, 14 m/s^2, 180 deg/s, 3000 deg/s^2."},
    {"imu-model", "--log LOG --robot ROBOT.yaml --out SIGNALS.csv",
     "the IMU model of eqs. (8)-(9) (core::imu_output) on the simulator's logged platform\n"
     "states (REFLEX_TRUTH x, xd, xdd) with the mounting `imu:` and the gravity\n"
     "`dynamics.gravity_mps2` of ROBOT.yaml: one CSV row per state, utime_us, the specific\n"
     "force f_S [m/s^2] and the angular rate omega_S [rad/s] in the sensor frame S (what\n"
     "`reflex report --calib-log` plots against the measured IMU)."},
    {"thresholds",
     "--log LOG[,LOG..] [--factor 2] [--skip-s 0.2]\n"
     "               [--config DETECTOR.yaml] [--out FILE] [--json FILE]",
     "per-method thresholds from contact-free logs' REFLEX_WRENCH (paper V-C): factor x\n"
     "the largest |estimate| per axis, the first S s of sample time of each log left out;\n"
     "--out writes a complete detector config: --config's (default config/detector.yaml)\n"
     "with the new thresholds, every other key kept; --json: max |estimate|, thresholds\n"
     "and samples per method of every method in the logs (what the Python tools read).\n"
     "The one derivation: `reflex scenario suite` and `reflex campaign` run this."},
};

const char* kNotes =
    "Logs are read through service::LogReader: a missing, empty, cut, corrupt or non-LCM log is\n"
    "refused with the byte offset; --allow-truncated (imu, dynamics, imu-model, thresholds) reads a log cut\n"
    "in its last event (a recording killed at the end) up to it, with a warning.\n"
    "Exit 1 if the input cannot be calibrated (bad log, missing channel, too short, not exciting\n"
    "enough, unwritable output; no output file is written); 2 on usage errors and an unreadable or\n"
    "invalid robot file.\n";

std::string overview() {
  std::string s = "reflex-calib: offline calibration from recorded LCM logs (Ceres).\n\nusage:\n";
  for (const Command& c : kCommands) {
    s += std::string("  reflex-calib ") + c.name + " " + c.synopsis + "\n";
    std::istringstream d(c.description);
    for (std::string line; std::getline(d, line);) s += "      " + line + "\n";
  }
  s += "  reflex-calib COMMAND --help: the command's flags (--flag VALUE and --flag=VALUE alike)\n\n";
  return s + kNotes + "\n" + cli::exit_code_help();
}

struct Args {
  std::string cmd, log, robot, out;
  bool quiet = false;
  bool allow_truncated = false;  // a log cut in its last event is read up to it
  double start_s = 0.0, duration_s = 0.0, factor = 2.0;
  // imu and dynamics: their flags set these directly (the options' defaults are the CLI's)
  ImuCalibOptions imu;
  DynIdentOptions dyn;
  // thresholds
  double skip_s = core::kThresholdSkipS;
  std::string config, json;
  // excitation
  long long seed = 7, starts = 4, iterations = 150, harmonics = 6;
  double base_frequency_hz = 0.5, exc_duration_s = 20.0, ramp_s = 1.0;
  core::Vec3 amplitude{0.16, 0.16, 24.0};  // [m, m, deg]
  double max_speed = 1.4, max_accel = 14.0, max_rate_dps = 180.0, max_angacc_dps2 = 3000.0;
};

using cli::UsageError;

constexpr double kHuge = 1e300;

// The sub-command's flags, bound to `a`.
cli::Parser command_parser(const Command& c, Args& a) {
  cli::Parser p("reflex-calib", c.description, c.name);
  const std::string cmd = c.name;
  const bool reads_log = cmd != "excitation";
  if (reads_log) {
    p.text("log", cmd == "thresholds" ? "LOG[,LOG..]" : "LOG",
           cmd == "thresholds" ? "the contact-free LCM log(s) to read (required)" : "the LCM log to read (required)",
           &a.log)
        .option("allow-truncated", "read a log cut in its last event up to it, with a warning",
                &a.allow_truncated);
  }
  if (cmd != "thresholds") p.text("robot", "ROBOT.yaml", "robot file (required)", &a.robot);
  p.text("out", "FILE",
         cmd == "thresholds" ? "the detector config to write (--out or --json required)"
                             : "the file to write (required)",
         &a.out)
      .option("quiet", "no progress output", &a.quiet);
  if (cmd == "imu" || cmd == "dynamics") {
    p.number("start", "S", "skip the first S s of the log (default 0)", &a.start_s, 0, kHuge)
        .number("duration", "S", "use S s from --start (default 0: all)", &a.duration_s, 0, kHuge)
        .number("cutoff", "HZ", "low-pass of the trajectory (default 30)",
                cmd == "imu" ? &a.imu.trajectory.cutoff_hz : &a.dyn.trajectory.cutoff_hz, -kHuge, kHuge);
  }
  if (cmd == "imu") {
    p.option("bias", "also fit gyro/accel bias", &a.imu.estimate_bias)
        .option("time-offset", "also fit the IMU delay", &a.imu.estimate_time_offset)
        .option("robust", "Huber loss", &a.imu.robust);
  }
  if (cmd == "dynamics") {
    p.number("holdout", "F", "last fraction of the log that validates, in (0, 0.9) (default 0.25)",
             &a.dyn.holdout_fraction, -kHuge, kHuge)
        .custom("torque-hold", "S|auto", "torque held S samples in [0, 1] (default 0), auto: estimated",
                [&a](const std::string& v) {
                  a.dyn.torque_hold_shift = v == "auto" ? -1.0 : cli::to_number("torque-hold", v, -kHuge, kHuge);
                })
        .custom("free-platform-mass", "", "identify theta4 too (else kept from ROBOT.yaml)",
                [&a](const std::string&) { a.dyn.fix_platform_mass = false; }, /*has_value=*/false)
        .custom("signals", "encoders|truth", "encoders (default) or REFLEX_TRUTH (sim logs)",
                [&a](const std::string& v) {
                  if (v != "encoders" && v != "truth")
                    throw UsageError("--signals: expected 'encoders' or 'truth', got '" + v + "'");
                  a.dyn.from_truth = v == "truth";
                });
  }
  if (cmd == "thresholds")
    p.number("factor", "F", "threshold = F x max |estimate| (default 2)", &a.factor, -kHuge, kHuge)
        .number("skip-s", "S", "leave out the first S s of sample time of each log (default 0.2)", &a.skip_s,
                -kHuge, kHuge)
        .text("config", "DETECTOR.yaml", "the config --out writes into (default config/detector.yaml)", &a.config)
        .text("json", "FILE", "also write max |estimate|, thresholds and samples per method as JSON", &a.json);
  if (cmd == "excitation") {
    p.integer("seed", "N", "first random seed (default 7)", &a.seed, 0, 1LL << 40)
        .integer("starts", "K", "random starts (default 4)", &a.starts, 1, 100)
        .integer("iterations", "N", "optimiser iterations per start (default 150)", &a.iterations, 1, 10000)
        .integer("harmonics", "H", "Fourier harmonics (default 6)", &a.harmonics, 1, 20)
        .number("base-frequency", "HZ", "in (0, 10] (default 0.5)", &a.base_frequency_hz, -kHuge, kHuge)
        .number("duration", "S", "trajectory length (default 20)", &a.exc_duration_s, -kHuge, kHuge)
        .number("ramp", "S", "ramp in and out (default 1)", &a.ramp_s, -kHuge, kHuge)
        .custom("amplitude", "X_M,Y_M,PHI_DEG", "amplitude per axis (default 0.16,0.16,24)",
                [&a](const std::string& v) {
                  std::vector<double> xs;
                  std::stringstream ss(v);
                  for (std::string item; std::getline(ss, item, ',');)
                    xs.push_back(cli::to_number("amplitude", item, -kHuge, kHuge));
                  if (xs.size() != 3 || *std::min_element(xs.begin(), xs.end()) <= 0.0)
                    throw UsageError("--amplitude: expected three positive numbers X_M,Y_M,PHI_DEG, got '" +
                                     v + "'");
                  a.amplitude = core::Vec3(xs[0], xs[1], xs[2]);
                })
        .number("max-speed", "MPS", "(default 1.4)", &a.max_speed, -kHuge, kHuge)
        .number("max-accel", "MPS2", "(default 14)", &a.max_accel, -kHuge, kHuge)
        .number("max-rate", "DPS", "(default 180)", &a.max_rate_dps, -kHuge, kHuge)
        .number("max-angacc", "DPS2", "(default 3000)", &a.max_angacc_dps2, -kHuge, kHuge);
  }
  p.epilog(kNotes);
  return p;
}

// The checks across flags (ranges the messages name together).
void check(const Args& a) {
  if (a.cmd == "excitation") {
    if (a.out.empty()) throw UsageError(a.cmd + ": --out FILE is required");
    if (a.robot.empty()) throw UsageError(a.cmd + ": --robot ROBOT.yaml is required");
    if (!(a.base_frequency_hz > 0.0 && a.base_frequency_hz <= 10.0))
      throw UsageError("--base-frequency must lie in (0, 10] Hz");
    if (!(a.ramp_s > 0.0) || !(a.exc_duration_s > 2.0 * a.ramp_s))
      throw UsageError("--ramp must be > 0 and --duration > 2 ramps");
    if (!(a.max_speed > 0 && a.max_accel > 0 && a.max_rate_dps > 0 && a.max_angacc_dps2 > 0))
      throw UsageError("--max-speed/--max-accel/--max-rate/--max-angacc must be > 0");
    return;
  }
  if (a.log.empty()) throw UsageError(a.cmd + ": --log LOG is required");
  if (a.cmd == "thresholds" && a.out.empty() && a.json.empty())
    throw UsageError(a.cmd + ": --out FILE or --json FILE is required");
  if (a.cmd != "thresholds" && a.out.empty()) throw UsageError(a.cmd + ": --out FILE is required");
  if (!(a.skip_s >= 0.0 && a.skip_s <= 1e4)) throw UsageError("--skip-s must lie in [0, 1e4] s");
  if (a.cmd != "thresholds" && a.robot.empty())
    throw UsageError(a.cmd + ": --robot ROBOT.yaml is required");
  const double holdout = a.dyn.holdout_fraction, hold = a.dyn.torque_hold_shift;
  if (!(holdout > 0.0 && holdout < 0.9)) throw UsageError("--holdout must lie in (0, 0.9)");
  if (!(hold == -1.0 || (hold >= 0.0 && hold <= 1.0)))
    throw UsageError("--torque-hold must be 'auto' or lie in [0, 1] samples");
  if (!(a.factor > 0.0)) throw UsageError("--factor must be > 0");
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

// What `imu` and `dynamics` start from: the robot file, its model, and the log cropped to
// --start / --duration.
struct Input {
  core::RobotConfig cfg;
  core::Model model;
  LogData log;
};

Input load_input(const Args& a, std::ostream& out) {
  core::RobotConfig cfg = config::load_robot(a.robot);
  core::Model model(cfg);
  LogData log = read_log(a.log, a.allow_truncated);
  warn_truncated(log.truncated, out);
  crop_log(log, a.start_s, a.duration_s);
  return Input{std::move(cfg), std::move(model), std::move(log)};
}

int run_imu(const Args& a, std::ostream& out) {
  const Input in = load_input(a, out);
  const ImuCalibOptions& opt = a.imu;
  if (!a.quiet)
    out << "reflex-calib imu: " << in.log.joints.size() << " joint and " << in.log.imu.size()
        << " IMU samples (" << in.log.n_malformed << " malformed skipped); start from p = ["
        << in.cfg.imu.position_m.transpose() << "] m, euler = [" << in.cfg.imu.euler_xyz_deg.transpose()
        << "] deg\n";
  const ImuCalibResult r = calibrate_imu(in.model, in.log, in.cfg.imu, opt, a.quiet ? nullptr : &out);
  print_report(r, opt, out);
  std::ostringstream extra;
  extra << header(a);
  if (opt.estimate_bias)
    extra << "# gyro bias [rad/s] " << r.gyro_bias_radps.transpose() << "; accel bias [m/s^2] "
          << r.accel_bias_mps2.transpose() << " (not part of the robot file)\n";
  if (opt.estimate_time_offset)
    extra << "# IMU time offset " << r.time_offset_s * 1e3 << " ms (not part of the robot file)\n";
  config::write_file_atomic(a.out, extra.str() + config::imu_yaml(r.mounting));
  out << "wrote " << a.out << "\n";
  return 0;
}

int run_dynamics(const Args& a, std::ostream& out) {
  const Input in = load_input(a, out);
  const DynIdentOptions& opt = a.dyn;
  if (!a.quiet)
    out << "reflex-calib dynamics: " << in.log.joints.size() << " joint samples ("
        << in.log.n_malformed << " malformed skipped)\n";
  const DynIdentResult r =
      opt.torque_hold_shift < 0.0 ? identify_dynamics_estimating_hold(in.model, in.log, opt, a.quiet ? nullptr : &out)
                          : identify_dynamics(in.model, in.log, opt, a.quiet ? nullptr : &out);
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
  opt.fourier.harmonics = static_cast<int>(a.harmonics);
  opt.fourier.duration_s = a.exc_duration_s;
  opt.fourier.ramp_s = a.ramp_s;
  opt.fourier.seed = static_cast<std::uint64_t>(a.seed);
  opt.limits.max_speed_mps = a.max_speed;
  opt.limits.max_accel_mps2 = a.max_accel;
  opt.limits.max_rate_radps = a.max_rate_dps * core::kDegToRad;
  opt.limits.max_angacc_radps2 = a.max_angacc_dps2 * core::kDegToRad;
  opt.starts = static_cast<int>(a.starts);
  opt.max_iterations = static_cast<int>(a.iterations);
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
  const std::string first = argc > 1 ? argv[1] : "";
  if (first == "--help" || first == "-h") {
    out << overview();
    return cli::kOk;
  }
  if (first == "--version") {
    out << "reflex-calib " << cli::version_string() << "\n";
    return cli::kOk;
  }
  Args a;
  a.cmd = first;
  try {
    if (a.cmd.empty()) throw UsageError("missing subcommand (imu, dynamics, excitation, imu-model or thresholds)");
    const Command* c = nullptr;
    for (const Command& k : kCommands)
      if (a.cmd == k.name) c = &k;
    if (!c) throw UsageError("unknown subcommand '" + a.cmd + "'");
    if (command_parser(*c, a).parse(argc, argv, out, 2) == cli::Parser::Outcome::kDone) return cli::kOk;
    check(a);
  } catch (const UsageError& e) {
    err << "reflex-calib" << (a.cmd.empty() ? "" : " " + a.cmd) << ": " << e.what()
        << " (see reflex-calib " << (a.cmd.empty() ? "" : a.cmd + " ") << "--help)\n";
    return cli::kUsage;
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
  } catch (const config::ConfigError& e) {  // the robot file: refused before any work
    err << "reflex-calib " << a.cmd << ": config error: " << e.what() << "; no output written\n";
    return cli::kUsage;
  } catch (const std::exception& e) {
    err << "reflex-calib " << a.cmd << ": error: " << e.what() << "; no output written\n";
  }
  return cli::kFailure;
}

}  // namespace reflex::calib
