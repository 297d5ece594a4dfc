// Offline signal processing for calibration: zero-phase Butterworth low-pass (forward-backward,
// non-causal, so no phase lag) and high-order central differences. Pure math, no LCM/Ceres; kept
// here until another module needs it (then it belongs in services/core).
#pragma once

#include <string>
#include <vector>

namespace reflex::calib {

// One second-order section in transposed direct form II: y = (b0 + b1 z^-1 + b2 z^-2) /
// (1 + a1 z^-1 + a2 z^-2) x.
struct Biquad {
  double b0 = 1.0, b1 = 0.0, b2 = 0.0, a1 = 0.0, a2 = 0.0;
};

// Digital Butterworth low-pass of even order (2, 4, 6, 8) by the bilinear transform with
// pre-warping, as a cascade of biquads. cutoff_hz in (0, fs/2). Throws std::invalid_argument.
std::vector<Biquad> butterworth_lowpass(int order, double cutoff_hz, double sample_rate_hz);

// Zero-phase filtering (forward then backward pass, magnitude |H|^2, no delay). The ends are
// extended by odd reflection (60 samples per section, at most n-1) and each section
// starts in its steady state for the first sample, which keeps edge transients small.
std::vector<double> filtfilt(const std::vector<Biquad>& sos, const std::vector<double>& x);

// First and second derivative of a uniformly sampled signal (step h) by 5-point central
// differences (error O(h^4)); one-sided lower-order stencils at the two samples of each end.
std::vector<double> derivative(const std::vector<double>& x, double h);
std::vector<double> second_derivative(const std::vector<double>& x, double h);

// Fit quality of a model against measured data (paper Fig. 7).
//   nrmse = RMSE(model - meas) / (max(meas) - min(meas))       (docs/testbench.md's definition)
//   snr_db = 10 log10( sum meas^2 / sum (meas - model)^2 )
struct FitQuality {
  double rmse = 0.0;
  double nrmse = 0.0;
  double snr_db = 0.0;
};
FitQuality fit_quality(const std::vector<double>& measured, const std::vector<double>& modelled);

}  // namespace reflex::calib
