// Small helpers shared by the core tests: a task-space grid and finite differences.
#pragma once
#include <cmath>
#include <vector>

#include "reflex/core/model.h"

namespace reflex::core::testing {

// Poses on a grid over the task space (|(x,y)| <= 0.35 m, |phi| <= 29 deg) that are reachable
// and within the singularity limits.
inline std::vector<Vec3> task_grid(const Model& m, int n_xy = 9, int n_phi = 5) {
  std::vector<Vec3> out;
  Workspace ws;
  const double R = m.config().limits.max_radius_m, P = m.config().limits.max_phi_rad;
  for (int i = 0; i < n_xy; ++i)
    for (int j = 0; j < n_xy; ++j)
      for (int k = 0; k < n_phi; ++k) {
        const Vec3 x(-R + 2 * R * i / (n_xy - 1), -R + 2 * R * j / (n_xy - 1),
                     -P + 2 * P * k / (n_phi - 1));
        if (std::hypot(x[0], x[1]) > R) continue;
        if (!m.kinematics(x, Vec3::Zero(), ws)) continue;
        if (!m.within_limits(ws)) continue;
        out.push_back(x);
      }
  return out;
}

inline double rel_err(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(1e-12, b.norm());
}

}  // namespace reflex::core::testing
