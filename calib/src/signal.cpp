#include "reflex/calib/signal.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace reflex::calib {

std::vector<Biquad> butterworth_lowpass(int order, double cutoff_hz, double sample_rate_hz) {
  if (order < 2 || order > 8 || order % 2 != 0)
    throw std::invalid_argument("butterworth_lowpass: order must be 2, 4, 6 or 8, got " +
                                std::to_string(order));
  if (!(sample_rate_hz > 0.0) || !(cutoff_hz > 0.0) || !(cutoff_hz < 0.5 * sample_rate_hz))
    throw std::invalid_argument("butterworth_lowpass: cutoff " + std::to_string(cutoff_hz) +
                                " Hz must lie in (0, " + std::to_string(0.5 * sample_rate_hz) +
                                ") Hz");
  const double K = std::tan(M_PI * cutoff_hz / sample_rate_hz);  // pre-warped analogue cutoff
  std::vector<Biquad> sos;
  for (int k = 1; k <= order / 2; ++k) {
    // Analogue pole pair k of the Butterworth prototype: s^2 + s/Q + 1.
    const double Q = 1.0 / (2.0 * std::sin((2.0 * k - 1.0) * M_PI / (2.0 * order)));
    const double norm = 1.0 / (1.0 + K / Q + K * K);
    Biquad s;
    s.b0 = K * K * norm;
    s.b1 = 2.0 * s.b0;
    s.b2 = s.b0;
    s.a1 = 2.0 * (K * K - 1.0) * norm;
    s.a2 = (1.0 - K / Q + K * K) * norm;
    sos.push_back(s);
  }
  return sos;
}

namespace {

// One pass through the cascade, each section started in steady state for input x[0].
void filter_pass(const std::vector<Biquad>& sos, std::vector<double>& x) {
  if (x.empty()) return;
  for (const Biquad& s : sos) {
    const double gain = (s.b0 + s.b1 + s.b2) / (1.0 + s.a1 + s.a2);  // DC gain
    const double y0 = gain * x[0];
    double z1 = y0 - s.b0 * x[0];
    double z2 = s.b2 * x[0] - s.a2 * y0;
    for (double& v : x) {
      const double in = v;
      const double y = s.b0 * in + z1;
      z1 = s.b1 * in - s.a1 * y + z2;
      z2 = s.b2 * in - s.a2 * y;
      v = y;
    }
  }
}

}  // namespace

std::vector<double> filtfilt(const std::vector<Biquad>& sos, const std::vector<double>& x) {
  const std::size_t n = x.size();
  if (n < 2) return x;
  const std::size_t pad = std::min<std::size_t>(n - 1, 60 * sos.size());
  // Odd reflection about the end points keeps value and slope continuous.
  std::vector<double> ext;
  ext.reserve(n + 2 * pad);
  for (std::size_t i = pad; i >= 1; --i) ext.push_back(2.0 * x[0] - x[i]);
  ext.insert(ext.end(), x.begin(), x.end());
  for (std::size_t i = 1; i <= pad; ++i) ext.push_back(2.0 * x[n - 1] - x[n - 1 - i]);
  filter_pass(sos, ext);
  std::reverse(ext.begin(), ext.end());
  filter_pass(sos, ext);
  std::reverse(ext.begin(), ext.end());
  return std::vector<double>(ext.begin() + static_cast<std::ptrdiff_t>(pad),
                             ext.begin() + static_cast<std::ptrdiff_t>(pad + n));
}

std::vector<double> derivative(const std::vector<double>& x, double h) {
  const std::size_t n = x.size();
  std::vector<double> d(n, 0.0);
  if (n < 2) return d;
  if (n < 5) {
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t a = i == 0 ? 0 : i - 1, b = i + 1 < n ? i + 1 : n - 1;
      d[i] = (x[b] - x[a]) / (static_cast<double>(b - a) * h);
    }
    return d;
  }
  for (std::size_t i = 2; i + 2 < n; ++i)
    d[i] = (x[i - 2] - 8.0 * x[i - 1] + 8.0 * x[i + 1] - x[i + 2]) / (12.0 * h);
  // Ends: 3-point one-sided at the outermost sample, central at the next one.
  d[0] = (-3.0 * x[0] + 4.0 * x[1] - x[2]) / (2.0 * h);
  d[1] = (x[2] - x[0]) / (2.0 * h);
  d[n - 2] = (x[n - 1] - x[n - 3]) / (2.0 * h);
  d[n - 1] = (3.0 * x[n - 1] - 4.0 * x[n - 2] + x[n - 3]) / (2.0 * h);
  return d;
}

std::vector<double> second_derivative(const std::vector<double>& x, double h) {
  const std::size_t n = x.size();
  std::vector<double> d(n, 0.0);
  if (n < 5) {
    if (n >= 3)
      for (std::size_t i = 0; i < n; ++i) {
        const std::size_t c = std::min(std::max<std::size_t>(i, 1), n - 2);
        d[i] = (x[c - 1] - 2.0 * x[c] + x[c + 1]) / (h * h);
      }
    return d;
  }
  for (std::size_t i = 2; i + 2 < n; ++i)
    d[i] = (-x[i - 2] + 16.0 * x[i - 1] - 30.0 * x[i] + 16.0 * x[i + 1] - x[i + 2]) /
           (12.0 * h * h);
  d[1] = (x[0] - 2.0 * x[1] + x[2]) / (h * h);
  d[0] = d[1];
  d[n - 2] = (x[n - 3] - 2.0 * x[n - 2] + x[n - 1]) / (h * h);
  d[n - 1] = d[n - 2];
  return d;
}

FitQuality fit_quality(const std::vector<double>& measured, const std::vector<double>& modelled) {
  FitQuality q;
  const std::size_t n = std::min(measured.size(), modelled.size());
  if (n == 0) return q;
  double se = 0.0, ss = 0.0;
  double lo = measured[0], hi = measured[0];
  for (std::size_t i = 0; i < n; ++i) {
    const double e = measured[i] - modelled[i];
    se += e * e;
    ss += measured[i] * measured[i];
    lo = std::min(lo, measured[i]);
    hi = std::max(hi, measured[i]);
  }
  q.rmse = std::sqrt(se / static_cast<double>(n));
  q.nrmse = hi > lo ? q.rmse / (hi - lo) : std::numeric_limits<double>::infinity();
  q.snr_db = se > 0.0 ? 10.0 * std::log10(ss / se) : std::numeric_limits<double>::infinity();
  return q;
}

}  // namespace reflex::calib
