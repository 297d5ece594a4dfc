#include "reflex/config/robot_yaml.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include <Eigen/Cholesky>

#include "reflex/core/model.h"

namespace reflex::config {
namespace {

using core::kDegToRad;

std::string fmt(double v) {
  std::ostringstream o;
  o.precision(12);
  o << v;
  return o.str();
}

template <class V>
std::string list(const V& v, int n, double scale = 1.0) {
  std::string s = "[";
  for (int i = 0; i < n; ++i) s += (i ? ", " : "") + fmt(v[i] * scale);
  return s + "]";
}

}  // namespace

core::RobotConfig read_robot(Reader& r) {
  core::RobotConfig cfg = core::RobotConfig::imes_bench();
  r.get("name", cfg.name);

  auto chains = r.children("chains");
  if (r.has("chains") && chains.size() != core::kNumChains)
    r.fail("chains", "a list of 3 chains", "a list of " + std::to_string(chains.size()));
  for (size_t i = 0; i < chains.size(); ++i) {
    Reader& c = chains[i];
    core::ChainConfig& ch = cfg.chains[i];
    c.get<2>("base_m", ch.base_m, true);
    double psi_deg = ch.base_angle_rad / kDegToRad;
    c.get("base_angle_deg", psi_deg, true);
    ch.base_angle_rad = psi_deg * kDegToRad;
    c.get_positive("l1_m", ch.l1_m, true);
    c.get_positive("l2_m", ch.l2_m, true);
    c.get("elbow", ch.elbow);
    if (ch.elbow != 1 && ch.elbow != -1) c.fail("elbow", "+1 or -1", std::to_string(ch.elbow));
    c.finish();
  }

  {
    Reader p = r.child("platform");
    p.get_positive("joint_radius_m", cfg.platform.joint_radius_m);
    std::vector<double> a;
    p.get("joint_angles_deg", a);
    if (p.has("joint_angles_deg")) {
      if (a.size() != 3) p.fail("joint_angles_deg", "a list of 3 numbers", "a list of " + std::to_string(a.size()));
      for (int i = 0; i < 3; ++i) cfg.platform.joint_angles_rad[i] = a[i] * kDegToRad;
    }
    p.finish();
  }
  {
    Reader c = r.child("com");
    c.get("s1_m", cfg.com.s1_m);
    c.check_range("s1_m", cfg.com.s1_m, 0.0, cfg.chains[0].l1_m);
    c.get("s2_m", cfg.com.s2_m);
    c.check_range("s2_m", cfg.com.s2_m, 0.0, cfg.chains[0].l2_m);
    c.finish();
  }
  {
    Reader m = r.child("mass");
    core::MassConfig& M = cfg.mass;
    const char* keys[] = {"m1_kg", "I1_kgm2", "m2_kg", "I2_kgm2", "mP_kg", "IP_kgm2"};
    double* vals[] = {&M.m1_kg, &M.I1_kgm2, &M.m2_kg, &M.I2_kgm2, &M.mP_kg, &M.IP_kgm2};
    for (int k = 0; k < 6; ++k) {
      m.get(keys[k], *vals[k]);
      m.check_positive(keys[k], *vals[k]);
    }
    m.finish();
  }
  const double l1_mean = cfg.mean_l1_m();
  // Defaults of the minimal parameters follow the mass properties unless given explicitly.
  cfg.dynamics.inertial = core::minimal_inertial(cfg.mass, cfg.com, l1_mean);
  cfg.dynamics.first_moment_link1_kgm = cfg.mass.m1_kg * cfg.com.s1_m + cfg.mass.m2_kg * l1_mean;
  cfg.dynamics.first_moment_link2_kgm = cfg.mass.m2_kg * cfg.com.s2_m;
  {
    Reader d = r.child("dynamics");
    std::vector<double> th;
    d.get("inertial", th);
    if (d.has("inertial")) {
      if (th.size() != core::kNumInertial)
        d.fail("inertial", "a list of 5 numbers (theta1..theta5)", "a list of " + std::to_string(th.size()));
      for (int k = 0; k < core::kNumInertial; ++k) {
        if (!(th[k] > 0)) d.fail("inertial[" + std::to_string(k) + "]", "a value > 0", fmt(th[k]));
        cfg.dynamics.inertial[k] = th[k];
      }
    }
    if (d.has("friction")) {
      const YAML::Node f = d.node()["friction"];
      if (!f.IsSequence() || f.size() != core::kNumChains)
        d.fail("friction", "a list of 3 lists [viscous_active, viscous_passive, coulomb_active, coulomb_passive]",
               f.IsSequence() ? "a list of " + std::to_string(f.size()) : "not a list");
      for (int i = 0; i < core::kNumChains; ++i) {
        const std::string key = "friction[" + std::to_string(i) + "]";
        if (!f[i].IsSequence() || f[i].size() != 4) d.fail(key, "a list of 4 numbers", "something else");
        double v[4];
        for (int k = 0; k < 4; ++k) {
          if (!YAML::convert<double>::decode(f[i][k], v[k]) || !std::isfinite(v[k]))
            d.fail(key + "[" + std::to_string(k) + "]", "a finite number", "'" + f[i][k].Scalar() + "'");
          if (v[k] < 0) d.fail(key + "[" + std::to_string(k) + "]", "a value >= 0", fmt(v[k]));
        }
        cfg.dynamics.friction[i] = {v[0], v[1], v[2], v[3]};
      }
    }
    d.mark_used("friction");
    d.get_positive("coulomb_smoothing_radps", cfg.dynamics.coulomb_smoothing_radps);
    d.get<3>("gravity_mps2", cfg.dynamics.gravity_mps2);
    std::vector<double> fm;
    d.get("first_moments_kgm", fm);
    if (d.has("first_moments_kgm")) {
      if (fm.size() != 2) d.fail("first_moments_kgm", "a list of 2 numbers", "a list of " + std::to_string(fm.size()));
      cfg.dynamics.first_moment_link1_kgm = fm[0];
      cfg.dynamics.first_moment_link2_kgm = fm[1];
    }
    d.finish();
  }
  {
    Reader m = r.child("imu");
    m.get<3>("position_m", cfg.imu.position_m);
    m.get<3>("euler_xyz_deg", cfg.imu.euler_xyz_deg);
    for (int k = 0; k < 3; ++k)
      if (std::abs(cfg.imu.euler_xyz_deg[k]) > 180.0)
        m.fail("euler_xyz_deg[" + std::to_string(k) + "]", "an angle in [-180, 180] deg", fmt(cfg.imu.euler_xyz_deg[k]));
    if (cfg.imu.position_m.norm() > 1.0)
      m.fail("position_m", "a mounting within 1 m of the platform origin", list(cfg.imu.position_m, 3));
    m.finish();
  }
  {
    Reader l = r.child("limits");
    core::LimitsConfig& L = cfg.limits;
    l.get_positive("max_radius_m", L.max_radius_m);
    double deg = L.max_phi_rad / kDegToRad;
    l.get_range("max_phi_deg", deg, 0.0, 90.0);
    L.max_phi_rad = deg * kDegToRad;
    deg = L.q_a_min_rad / kDegToRad;
    l.get("q_a_min_deg", deg);
    L.q_a_min_rad = deg * kDegToRad;
    deg = L.q_a_max_rad / kDegToRad;
    l.get("q_a_max_deg", deg);
    L.q_a_max_rad = deg * kDegToRad;
    if (!(L.q_a_max_rad > L.q_a_min_rad))
      l.fail("q_a_max_deg", "a value > q_a_min_deg", fmt(L.q_a_max_rad / kDegToRad));
    l.get_range("min_det_dk", L.min_det_dk, 0.0, 1.0);
    l.get_range("min_det_ik", L.min_det_ik, 0.0, 1.0);
    l.finish();
  }
  {
    Reader h = r.child("home");
    core::Vec2 p(cfg.home_x[0], cfg.home_x[1]);
    h.get<2>("position_m", p);
    double phi_deg = cfg.home_x[2] / kDegToRad;
    h.get("phi_deg", phi_deg);
    cfg.home_x = core::Vec3(p.x(), p.y(), phi_deg * kDegToRad);
    h.finish();
  }
  r.finish();
  validate_robot(cfg, r.file());
  return cfg;
}

void validate_robot(const core::RobotConfig& cfg, const std::string& file) {
  const core::Model model(cfg);
  core::Workspace ws;
  if (!model.kinematics(cfg.home_x, core::Vec3::Zero(), ws))
    throw ConfigError(file + ": key 'home': expected a reachable pose, got " +
                      list(cfg.home_x, 3) + " (unreachable for the given link lengths)");
  const char* why = nullptr;
  if (!model.within_limits(ws, &why))
    throw ConfigError(file + ": key 'home': expected a pose inside the limits and away from "
                      "singularities, got " + list(cfg.home_x, 3) + ": " + why +
                      " (det_dk " + fmt(ws.det_dk) + ", det_ik " + fmt(ws.det_ik) + ")");
  // M_x must be positive definite at home (the inertial parameters are physical).
  model.dynamics(ws);
  Eigen::LLT<core::Mat3> llt(ws.M_x);
  if (llt.info() != Eigen::Success)
    throw ConfigError(file + ": key 'dynamics.inertial': expected parameters giving a positive "
                      "definite inertia matrix, got " + list(cfg.dynamics.inertial, 5));
}

core::RobotConfig load_robot(const std::string& path) {
  Reader r(load_file(path), path);
  return read_robot(r);
}

std::string imu_yaml(const core::ImuMountingConfig& imu) {
  return "imu:\n  position_m: " + list(imu.position_m, 3) +
         "        # [m] (E)p_S\n  euler_xyz_deg: " + list(imu.euler_xyz_deg, 3) +
         "     # [deg] intrinsic x-y-z, S relative to E\n";
}

std::string dynamics_yaml(const core::DynamicsConfig& d) {
  std::string s = "dynamics:\n  inertial: " + list(d.inertial, 5) + "   # theta1..theta5\n  friction:   # per chain [viscous active, viscous passive, coulomb active, coulomb passive]\n";
  for (const auto& f : d.friction)
    s += "    - [" + fmt(f.viscous_active_Nms) + ", " + fmt(f.viscous_passive_Nms) + ", " +
         fmt(f.coulomb_active_Nm) + ", " + fmt(f.coulomb_passive_Nm) + "]\n";
  return s;
}

void write_file_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream o(tmp, std::ios::trunc);
    if (!o) throw ConfigError(path + ": cannot write (" + std::strerror(errno) + ")");
    o << text;
    o.flush();
    if (!o) {
      std::remove(tmp.c_str());
      throw ConfigError(path + ": write failed");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string err = std::strerror(errno);
    std::remove(tmp.c_str());
    throw ConfigError(path + ": cannot rename temporary file into place (" + err + ")");
  }
}

}  // namespace reflex::config
