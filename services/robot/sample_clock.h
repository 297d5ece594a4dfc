// The robot side's one sample period (issue 17): every sample time, message utime, sample count
// and realtime deadline of the robot side derives from the scenario's `sample_period_s`.
#pragma once

#include <cmath>
#include <cstdint>

namespace reflex::robot {

// [s] the default period (the bench's 1 kHz loop). Used only where no scenario is at hand (tests,
// start-up defaults); the running code takes the configured value.
inline constexpr double kDefaultSamplePeriod_s = 1e-3;
// [s] accepted range of sample_period_s: above the realtime loop's fixed wake-up margins (150 us
// before the deadline) and below what a contact reaction tolerates; a whole number of microseconds
// because message utime is in microseconds.
inline constexpr double kMinSamplePeriod_s = 5e-4;
inline constexpr double kMaxSamplePeriod_s = 0.1;

// Sample index <-> time for one period T. At T = 1 ms every conversion gives the same doubles as
// the literal 1e-3 / 1000.0 it replaces (1 / 0.001 == 1000.0 and 0.001 * 1000 == 1.0 exactly).
class SampleClock {
 public:
  explicit SampleClock(double period_s = kDefaultSamplePeriod_s)
      : T_(period_s),
        rate_(1.0 / period_s),
        period_ms_(period_s * 1000.0),
        us_(std::llround(period_s * 1e6)),
        ns_(std::llround(period_s * 1e9)) {}
  double period_s() const { return T_; }
  double rate_hz() const { return rate_; }
  double period_ms() const { return period_ms_; }
  std::int64_t period_us() const { return us_; }
  std::int64_t period_ns() const { return ns_; }
  // [s] sample time t_k = k T.
  double t(std::int64_t k) const { return static_cast<double>(k) * T_; }
  // [us] the utime of sample k's messages.
  std::int64_t utime(std::int64_t k) const { return k * us_; }
  // The sample nearest to sample time t_s [s].
  std::int64_t sample_at(double t_s) const { return std::llround(t_s * rate_); }
  // [samples] nearest whole number of samples in ms milliseconds.
  std::int64_t samples_in_ms(double ms) const { return std::llround(ms / period_ms_); }

 private:
  double T_, rate_, period_ms_;
  std::int64_t us_, ns_;
};

// "" if period_s is a valid sample period, else what is expected (for config errors).
inline const char* sample_period_problem(double period_s) {
  if (!std::isfinite(period_s) || period_s < kMinSamplePeriod_s - 1e-15 || period_s > kMaxSamplePeriod_s + 1e-15)
    return "a period [s] in [0.0005, 0.1]";
  if (std::abs(period_s * 1e6 - std::round(period_s * 1e6)) > 1e-6)
    return "a whole number of microseconds (message utime is in us)";
  return "";
}

}  // namespace reflex::robot
