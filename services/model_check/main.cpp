// reflex-model-check: self-check of the robot model over the task space of a robot file,
// printing its figures (IK/FK round trip, Jacobian errors, inertia, singularity margins).
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>

#include <Eigen/Eigenvalues>

#include "reflex/config/robot_yaml.h"
#include "reflex/core/model.h"
#include "reflex/service/cli.h"
#include "reflex/service/runtime.h"

using namespace reflex::core;

namespace {
const char* kDefaultRobot = "config/robots/imes_bench.yaml";
}  // namespace

int main(int argc, char** argv) {
  namespace cli = reflex::cli;
  std::string path = kDefaultRobot;
  cli::Parser p("reflex-model-check",
                "Self-check of the 3-RRR model over the task space: IK/FK round trip, Jacobians vs finite\n"
                "differences, M_x. A relative FILE (default " + std::string(kDefaultRobot) + ") is also tried\n"
                "below $REFLEX_DATA_DIR, the install prefix's share/reflex and the source tree, as by the\n"
                "services. Exit 0: PASS, 1: FAIL, 2: bad arguments or an unreadable robot file.");
  p.text("robot", "FILE", "robot description (YAML)", &path);
  p.parse_or_exit(argc, argv);
  path = reflex::service::resolve_path(path, REFLEX_SOURCE_DIR);
  const RobotConfig cfg =
      cli::load_or_exit<std::exception>("reflex-model-check", [&] { return reflex::config::load_robot(path); });
  const Model m(cfg);
  Workspace ws, wp, wm;
  const double R = cfg.limits.max_radius_m, P = cfg.limits.max_phi_rad;
  int n = 0, n_out = 0, max_it = 0;
  double fk_err = 0, j_err = 0, min_eig = 1e9, max_eig = 0, min_dk = 1e9, min_ik = 1e9;
  for (int i = 0; i <= 20; ++i)
    for (int j = 0; j <= 20; ++j)
      for (int k = 0; k <= 8; ++k) {
        const Vec3 x(-R + 0.1 * R * i, -R + 0.1 * R * j, -P + 0.25 * P * k);
        if (std::hypot(x[0], x[1]) > R) continue;
        if (!m.kinematics(x, Vec3::Zero(), ws) || !m.within_limits(ws)) { ++n_out; continue; }
        ++n;
        min_dk = std::min(min_dk, ws.det_dk);
        min_ik = std::min(min_ik, ws.det_ik);
        Vec3 xs = x + Vec3(0.005, 0.005, 0.02);
        int it = 0;
        if (m.forward_kinematics(Vec3(ws.q[0], ws.q[3], ws.q[6]), xs, {}, &it) != FkStatus::kConverged) fk_err = 1e9;
        fk_err = std::max(fk_err, (xs - x).norm());
        max_it = std::max(max_it, it);
        Mat3 Jfd;
        for (int c = 0; c < 3; ++c) {
          Vec3 d = Vec3::Zero();
          d[c] = 1e-6;
          m.kinematics(x + d, Vec3::Zero(), wp);
          m.kinematics(x - d, Vec3::Zero(), wm);
          for (int r = 0; r < 3; ++r) Jfd(r, c) = (wp.q[3 * r] - wm.q[3 * r]) / 2e-6;
        }
        j_err = std::max(j_err, (Jfd - ws.J_qa_x).norm() / ws.J_qa_x.norm());
        m.dynamics(ws);
        Eigen::SelfAdjointEigenSolver<Mat3> es(ws.M_x);
        min_eig = std::min(min_eig, es.eigenvalues().minCoeff());
        max_eig = std::max(max_eig, es.eigenvalues().maxCoeff());
      }
  m.kinematics(cfg.home_x, Vec3::Zero(), ws);
  std::printf("reflex-model-check: %s (%s)\n", cfg.name.c_str(), path.c_str());
  std::printf("  home active joints [deg]: %.3f %.3f %.3f\n", ws.q[0] / kDegToRad, ws.q[3] / kDegToRad, ws.q[6] / kDegToRad);
  std::printf("  grid poses within limits: %d (outside limits/singular: %d)\n", n, n_out);
  std::printf("  IK->FK round trip: max error %.2e, max Newton iterations %d\n", fk_err, max_it);
  std::printf("  J_qa_x vs finite differences: max relative error %.2e\n", j_err);
  std::printf("  M_x eigenvalues over the grid: [%.4f, %.4f]\n", min_eig, max_eig);
  std::printf("  singularity margins: min det_dk %.3f (limit %.3f), min det_ik %.3f (limit %.3f)\n",
              min_dk, cfg.limits.min_det_dk, min_ik, cfg.limits.min_det_ik);
  const bool ok = fk_err < 1e-10 && j_err < 1e-6 && min_eig > 0 && n > 0;
  std::printf("  result: %s\n", ok ? "PASS" : "FAIL");
  return ok ? 0 : 1;
}
