// Zero-phase Butterworth filtering and high-order differences (calib/signal.h).
#include <catch2/catch.hpp>

#include <cmath>

#include "reflex/calib/signal.h"

using namespace reflex::calib;

namespace {
std::vector<double> sine(double f, double fs, int n, double ph = 0.0) {
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) v[i] = std::sin(2 * M_PI * f * i / fs + ph);
  return v;
}
double amplitude_mid(const std::vector<double>& v) {
  double a = 0;
  for (std::size_t i = v.size() / 4; i < 3 * v.size() / 4; ++i) a = std::max(a, std::abs(v[i]));
  return a;
}
}  // namespace

TEST_CASE("Butterworth: unit DC gain, -3 dB per pass at the cutoff, zero phase", "[signal]") {
  const double fs = 1000, fc = 30;
  const auto sos = butterworth_lowpass(4, fc, fs);
  REQUIRE(sos.size() == 2);
  for (const auto& s : sos) CHECK((s.b0 + s.b1 + s.b2) / (1 + s.a1 + s.a2) == Approx(1.0));
  // filtfilt applies |H|^2: 0.5 at the cutoff.
  const auto y = filtfilt(sos, sine(fc, fs, 4000));
  CHECK(amplitude_mid(y) == Approx(0.5).margin(2e-3));
  // Far in the passband: unchanged, no delay (sample-wise equal).
  const auto x1 = sine(1.0, fs, 4000, 0.3);
  const auto y1 = filtfilt(sos, x1);
  double err_mid = 0, err_end = 0;
  for (std::size_t i = 0; i < x1.size(); ++i) {
    const bool end = i < 250 || i + 250 >= x1.size();  // 0.25 s at each end (the calib trim)
    double& e = end ? err_end : err_mid;
    e = std::max(e, std::abs(y1[i] - x1[i]));
  }
  CHECK(err_mid < 1e-9);
  CHECK(err_end < 1e-3);  // odd reflection + steady-state start keep the edge transient small
  // Stopband: 150 Hz attenuated by |H|^2 = 1 / (1 + 5^8) ~ 2.6e-6.
  CHECK(amplitude_mid(filtfilt(sos, sine(150, fs, 4000))) < 1e-5);
  CHECK_THROWS(butterworth_lowpass(3, fc, fs));
  CHECK_THROWS(butterworth_lowpass(4, 600, fs));
}

TEST_CASE("5-point differences: O(h^4) on a sine", "[signal]") {
  const double fs = 1000, f = 2.0, w = 2 * M_PI * f;
  const auto x = sine(f, fs, 2000);
  const auto d = derivative(x, 1.0 / fs);
  const auto dd = second_derivative(x, 1.0 / fs);
  double e1 = 0, e2 = 0;
  for (int i = 2; i < 1998; ++i) {
    e1 = std::max(e1, std::abs(d[i] - w * std::cos(w * i / fs)));
    e2 = std::max(e2, std::abs(dd[i] + w * w * std::sin(w * i / fs)));
  }
  CHECK(e1 / w < 1e-9);
  CHECK(e2 / (w * w) < 1e-8);
}

TEST_CASE("fit quality: NRMSE by range, SNR in dB", "[signal]") {
  const std::vector<double> m = {0, 1, 2, 3, 4}, mod = {0.1, 1.1, 2.1, 3.1, 4.1};
  const FitQuality q = fit_quality(m, mod);
  CHECK(q.rmse == Approx(0.1));
  CHECK(q.nrmse == Approx(0.1 / 4));
  CHECK(q.snr_db == Approx(10 * std::log10(30.0 / 0.05)));
}
