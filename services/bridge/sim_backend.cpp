#include "sim_backend.h"

#include <algorithm>
#include <cmath>

namespace reflex::bridge {

core::RobotConfig simulated_model_config(const core::RobotConfig& robot) {
  core::RobotConfig c = robot;
  // th1, th3 at the mean link-1 length, as the robot-file loader derives them (Model::chain_kappa
  // gives each chain its own).
  c.dynamics.inertial = core::minimal_inertial(robot.mass, robot.com, robot.mean_l1_m());
  return c;
}

Vec3 contact_wrench_x(const core::Model& model, const SampleTruth& tr, core::Workspace& ws) {
  // Eq. (2): F_ext,x = sum_c J_{x_C,x}^T [f_c; 0] at the touching points.
  Vec3 F = Vec3::Zero();
  if (tr.n_contacts == 0 || !model.kinematics(tr.x, tr.xd, ws)) return F;
  for (int c = 0; c < tr.n_contacts; ++c) {
    const ContactInfo& ci = tr.contacts[c];
    const core::BodyRef b = body_ref(ci.body);
    Vec2 origin;
    double ang;
    if (b.kind == core::BodyRef::kPlatform) {
      origin = tr.x.head<2>();
      ang = tr.x[2];
    } else if (b.kind == core::BodyRef::kLink1) {
      origin = model.config().chains[b.chain].base_m;
      ang = ws.alpha[b.chain];
    } else {
      origin = ws.B[b.chain];
      ang = ws.beta[b.chain];
    }
    // Contact point in the body frame (link: along / across the link from its proximal joint).
    const double cs = std::cos(ang), sn = std::sin(ang);
    const Vec2 d = ci.point_m - origin;
    const Vec2 p_body(cs * d.x() + sn * d.y(), -sn * d.x() + cs * d.y());
    const core::Mat3 J = model.contact_jacobian(ws, b, p_body);
    F += J.transpose() * Vec3(ci.force_N[0], ci.force_N[1], 0.0);
  }
  return F;
}

SimBackend::SimBackend(const robot::ScenarioConfig& sc, const core::RobotConfig& robot)
    : sc_(sc),
      robot_(robot),
      clock_(sc.sample_period_s),
      model_(simulated_model_config(robot)),
      enc_(sc.sim.encoder, core::derive_seed(sc.seed, 1)),
      torque_(sc.sim.torque, core::derive_seed(sc.seed, 2)),
      imu_(sc.sim.imu.noise, core::derive_seed(sc.seed, 3)),
      // [samples] the transport delay (load_scenario checks it is a whole number of samples).
      imu_delay_(static_cast<int>(clock_.samples_in_ms(sc.sim.imu.delay_ms))) {
  const FaultConfig& fc = sc.sim.faults;
  for (std::size_t i = 0; i < fc.imu_drop_start_s.size(); ++i) {
    const std::int64_t k0 = clock_.sample_at(fc.imu_drop_start_s[i]);
    imu_drops_.emplace_back(k0, k0 + clock_.samples_in_ms(fc.imu_drop_ms[i]));
  }
  for (double t : fc.nan_imu_s) nan_imu_k_.push_back(clock_.sample_at(t));
  for (double t : fc.nan_joints_s) nan_joints_k_.push_back(clock_.sample_at(t));
  for (double t : fc.nan_encoders_s) nan_encoders_k_.push_back(clock_.sample_at(t));
}

void SimBackend::start(const robot::BackendStart& s) {
  sim_ = std::make_unique<Sim>(robot_, sc_.sim, sc_.obstacle, s.x0_E, s.sample_period_s);
}

bool SimBackend::imu_dropped(std::int64_t k) const {
  for (const auto& d : imu_drops_)
    if (k >= d.first && k < d.second) return true;
  return false;
}

void SimBackend::platform_state(std::int64_t, Vec3& x, Vec3& xd) { sim_->platform_state(x, xd); }

void SimBackend::apply_torques(std::int64_t, const Vec3& tau) {
  sim_->finish_sample();  // normally done while waiting for the previous answer
  sim_->begin_sample(tau, truth_);
}

void SimBackend::measure(std::int64_t k, robot::Measurements& m) {
  m.in_contact = truth_.n_contacts > 0;
  const Vec3 q = enc_.measure(truth_.q_a);
  const Vec3 qd = k == 0 ? Vec3::Zero() : Vec3((q - q_prev_) / clock_.period_s());
  q_prev_ = q;
  const Vec3 tau_meas = torque_.measure(truth_.tau_m);
  ImuSample s;
  s.k = k;
  imu_.measure(truth_.f_S, truth_.omega_S, s.f, s.w);
  imu_delay_.push(s);

  ImuSample out;
  const bool have_imu = imu_delay_.delayed(out);
  m.imu_lost = have_imu && imu_dropped(out.k);  // fault drill: measured, never sent
  m.imu = have_imu && !m.imu_lost;
  if (m.imu) {
    m.imu_k = out.k;
    m.f_S_mps2 = out.f;
    m.omega_S_radps = out.w;
    if (std::find(nan_imu_k_.begin(), nan_imu_k_.end(), out.k) != nan_imu_k_.end())
      m.f_S_mps2[0] = m.omega_S_radps[0] = std::nan("");  // fault drill
  }
  m.q_a_rad = q;
  m.qd_a_radps = qd;
  m.tau_m_Nm = tau_meas;
  const bool nan_joints = std::find(nan_joints_k_.begin(), nan_joints_k_.end(), k) != nan_joints_k_.end();
  if (nan_joints || std::find(nan_encoders_k_.begin(), nan_encoders_k_.end(), k) != nan_encoders_k_.end()) {
    m.q_a_rad[0] = m.qd_a_radps[0] = std::nan("");  // fault drill
    if (nan_joints) m.tau_m_Nm[0] = std::nan("");    // encoders: torques finite
  }
}

void SimBackend::truth(std::int64_t, reflex::truth_t& m) {
  const SampleTruth& tr = truth_;
  for (int i = 0; i < 3; ++i) {
    m.x_E[i] = tr.x[i];
    m.xd_E[i] = tr.xd[i];
    m.xdd_E[i] = tr.xdd[i];
    m.q_a_rad[i] = tr.q_a[i];
    m.tau_m_Nm[i] = tr.tau_m[i];
  }
  const Vec3 F = contact_wrench_x(model_, tr, ws_truth_);
  for (int i = 0; i < 3; ++i) m.wrench_ext_x[i] = F[i];
  m.contact_force_n = tr.contact_force_n;
  m.contact_force_window_n = tr.contact_force_window_n;
  m.bodies.resize(0);
  for (int b = 0; b < kNumBodies; ++b)
    if (tr.body_mask & (1u << b)) m.bodies.emplace_back(body_name(b));
  m.n_bodies = static_cast<std::int16_t>(m.bodies.size());
  m.loop_closure_err_m = tr.loop_closure_err_m;
}

void SimBackend::finish_sample(std::int64_t) { sim_->finish_sample(); }

}  // namespace reflex::bridge
