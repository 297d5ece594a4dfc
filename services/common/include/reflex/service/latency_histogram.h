#pragma once
// Fixed-bin latency histogram for the 1 kHz path: record() never allocates; quantiles are read off
// the bins (resolution = bin width), so a service can report p50/p99 of its own round trips on the
// status channel over a whole run without keeping the samples.
#include <algorithm>
#include <cstdint>
#include <vector>

namespace reflex::service {

class LatencyHistogram {
 public:
  // bins of width bin_us from 0 to max_us; longer values land in the last bin (and in max_us()).
  explicit LatencyHistogram(std::int64_t bin_us = 2, std::int64_t max_us = 20000)
      : bin_us_(bin_us), bins_(static_cast<std::size_t>(max_us / bin_us + 1), 0) {}

  void record(std::int64_t us) {
    if (us < 0) us = 0;
    const std::size_t b = std::min<std::size_t>(static_cast<std::size_t>(us / bin_us_), bins_.size() - 1);
    ++bins_[b];
    ++n_;
    max_ = std::max(max_, us);
  }
  std::int64_t count() const { return n_; }
  std::int64_t max_us() const { return max_; }
  // Upper edge of the bin holding quantile q (0..1): the smallest t with share(<= t) >= q.
  std::int64_t quantile_us(double q) const {
    if (n_ == 0) return 0;
    const double need = q * static_cast<double>(n_);
    std::int64_t acc = 0;
    for (std::size_t b = 0; b < bins_.size(); ++b) {
      acc += bins_[b];
      if (static_cast<double>(acc) >= need)  // the last bin is the overflow: its edge means nothing
        return b + 1 == bins_.size() ? max_ : std::min<std::int64_t>((b + 1) * bin_us_, max_);
    }
    return max_;
  }
  // Number of samples of at most us.
  std::int64_t count_within(std::int64_t us) const {
    std::int64_t acc = 0;
    const std::size_t last = std::min<std::size_t>(static_cast<std::size_t>(us / bin_us_), bins_.size());
    for (std::size_t b = 0; b < last; ++b) acc += bins_[b];
    return acc;
  }

 private:
  std::int64_t bin_us_;
  std::vector<std::int64_t> bins_;
  std::int64_t n_ = 0;
  std::int64_t max_ = 0;
};

}  // namespace reflex::service
