// Excitation optimiser (reflex-calib excitation): the optimised Fourier coefficients keep every
// limit and condition the regressor better than the random start they came from.
#include <catch2/catch.hpp>

#include "reflex/calib/excitation.h"
#include "reflex/core/trajectory.h"

using namespace reflex;
using namespace reflex::calib;

namespace {

ExcitationOptions options() {
  ExcitationOptions o;
  o.fourier.amplitude = core::Vec3(0.16, 0.16, 24.0 * core::kDegToRad);
  o.fourier.base_frequency_hz = 0.5;
  o.fourier.harmonics = 6;
  o.fourier.duration_s = 20.0;
  o.fourier.ramp_s = 1.0;
  o.fourier.seed = 7;
  o.limits = {1.4, 14.0, 180.0 * core::kDegToRad, 3000.0 * core::kDegToRad};
  o.starts = 1;
  o.max_iterations = 25;
  return o;
}

}  // namespace

TEST_CASE("explicit Fourier coefficients reproduce the random series they were read from",
          "[excitation]") {
  const ExcitationOptions o = options();
  const core::FourierTrajectory random(o.fourier, o.limits);
  core::FourierConfig f = o.fourier;
  f.sin_coeffs = random.sin_coeffs();
  f.cos_coeffs = random.cos_coeffs();
  f.seed = 12345;  // unused with explicit coefficients
  const core::FourierTrajectory expl(f, o.limits);
  core::TrajectorySample a, b;
  for (double t : {0.0, 0.3, 1.7, 9.1, 19.5, 20.0}) {
    random.eval(t, a);
    expl.eval(t, b);
    CHECK((a.x - b.x).norm() == Approx(0.0).margin(1e-15));
    CHECK((a.xdd - b.xdd).norm() == Approx(0.0).margin(1e-12));
  }
}

TEST_CASE("optimised excitation: within all limits, lower condition number than its start",
          "[excitation]") {
  const core::Model model(core::RobotConfig::imes_bench());
  const ExcitationOptions o = options();
  const ExcitationResult r = optimise_excitation(model, o, nullptr);
  REQUIRE(r.fourier.sin_coeffs.size() == 6);
  REQUIRE(r.fourier.cos_coeffs.size() == 6);
  const core::FourierTrajectory tr(r.fourier, o.limits);
  // Exact limits at 1 kHz: task space, singularity guards, joint range, speed and acceleration.
  CHECK(core::check_trajectory(model, tr) == "");
  CHECK(core::check_motion_limits(tr, o.limits) == "");
  const core::LimitsConfig& L = model.config().limits;
  CHECK(r.optimised.min_det_dk >= L.min_det_dk);
  CHECK(r.optimised.min_det_ik >= L.min_det_ik);
  CHECK(r.optimised.max_radius <= L.max_radius_m);
  CHECK(r.optimised.v_max <= o.limits.max_speed_mps);
  CHECK(r.optimised.a_max <= o.limits.max_accel_mps2);
  CHECK(r.optimised.w_max <= o.limits.max_rate_radps);
  CHECK(r.optimised.alpha_max <= o.limits.max_angacc_radps2);
  // The start is the random series of the same seed (the scenario's former excitation).
  const core::FourierTrajectory random(o.fourier, o.limits);
  const ExcitationQuality q0 = excitation_quality(model, random, o);
  CHECK(r.start.condition_scaled == Approx(q0.condition_scaled).epsilon(1e-12));
  INFO("condition number random " << r.start.condition_scaled << ", optimised "
                                  << r.optimised.condition_scaled);
  CHECK(r.optimised.condition_scaled < 0.85 * r.start.condition_scaled);
  // And the trajectory moves: starts and ends at rest in the centre.
  core::TrajectorySample s;
  tr.eval(0.0, s);
  CHECK(s.x.norm() == Approx(0.0).margin(1e-12));
  CHECK(s.xd.norm() == Approx(0.0).margin(1e-12));
}

TEST_CASE("with theta4 free the regressor is structurally ill-conditioned (platform mass vs link-2 tips)",
          "[excitation]") {
  // Identical chains: exactly rank-deficient; the bench's per-chain lengths leave ~1e3-1e4.
  ExcitationOptions o = options();
  o.fix_platform_mass = false;
  const core::FourierTrajectory random(o.fourier, o.limits);
  const core::Model bench(core::RobotConfig::imes_bench());
  CHECK(excitation_quality(bench, random, o).condition_scaled > 1e3);
  o.fix_platform_mass = true;
  CHECK(excitation_quality(bench, random, o).condition_scaled < 20.0);
}
