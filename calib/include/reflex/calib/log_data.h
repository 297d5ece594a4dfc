// Recorded LCM logs as arrays for offline calibration. Only the channels the calibration needs
// are decoded; malformed messages are counted and skipped, never fatal (a broken log is).
#pragma once

#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "reflex/channels.h"
#include "reflex/core/robot_config.h"
#include "reflex/service/log_reader.h"

namespace reflex::calib {

// Every bad-input condition (missing channel, too short, not exciting, unwritable output) is a
// CalibError with a message naming what is missing; the CLI prints it and exits != 0.
class CalibError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The channels calibration reads, from the one list (lcmtypes/channels.txt).
inline constexpr const char* kJointsChannel = service::channel::kJoints;
inline constexpr const char* kImuChannel = service::channel::kImu;
inline constexpr const char* kTruthChannel = service::channel::kTruth;  // sim bridge only

struct JointSample {
  std::int64_t utime = 0;  // [us] sample time
  core::Vec3 q_a_rad = core::Vec3::Zero();
  core::Vec3 qd_a_radps = core::Vec3::Zero();
  core::Vec3 tau_m_Nm = core::Vec3::Zero();
};

struct ImuSample {
  std::int64_t utime = 0;  // [us] time the IMU measured at
  core::Vec3 f_S_mps2 = core::Vec3::Zero();
  core::Vec3 omega_S_radps = core::Vec3::Zero();
};

// The simulator's ground truth of one sample (truth_t): the state at t_k and the torque applied
// from t_k on, for which eq. (1) holds exactly at t_k.
struct TruthSample {
  std::int64_t utime = 0;  // [us]
  core::Vec3 x = core::Vec3::Zero(), xd = core::Vec3::Zero(), xdd = core::Vec3::Zero();  // world 0
  core::Vec3 tau_m_Nm = core::Vec3::Zero();
};

struct LogData {
  std::string path;
  std::vector<JointSample> joints;  // sorted by utime, duplicates removed
  std::vector<ImuSample> imu;       // sorted by utime, duplicates removed
  std::vector<TruthSample> truth;   // sorted by utime, duplicates removed (sim logs only)
  std::size_t n_malformed = 0;      // messages on the wanted channels that failed to decode
  std::size_t n_events = 0;         // all events in the file
  std::string truncated;            // allow_truncated: what a cut last event lost ("" if none)
};

// Calls fn for every event of the LCM log at `path` (service::LogReader). Throws CalibError if
// the file is missing, empty, not an LCM log, or has a corrupt or truncated event (the message
// names the file and byte offset); allow_truncated: a cut last event ends the log instead.
// Returns what a cut last event lost ("" if none).
std::string for_each_event(const std::string& path, bool allow_truncated,
                           const std::function<void(const service::LogEvent&)>& fn);

// Reads REFLEX_JOINTS, REFLEX_IMU and REFLEX_TRUTH from an LCM log file through for_each_event
// (same refusals; LogData::truncated says what a cut last event lost). Missing channels give
// empty vectors (the calibration names what it lacks).
LogData read_log(const std::string& path, bool allow_truncated = false);

// Keeps the samples with utime in [t_first + start_s, t_first + start_s + duration_s]
// (duration_s <= 0: to the end); t_first is the first joint sample.
void crop_log(LogData& log, double start_s, double duration_s);

}  // namespace reflex::calib
