// Uses the installed reflex package: the bench's model (inverse then forward kinematics at a pose),
// the momentum-observer-free direct method's inputs, and a message type encoded and decoded.
#include <cmath>
#include <cstdio>
#include <fstream>

#include "reflex/core/model.h"
#include "reflex/joints_t.hpp"

int main() {
  using namespace reflex::core;
  const Model model(RobotConfig::imes_bench());
  const Vec3 x(0.05, -0.03, 0.1);
  Vec9 q;
  if (model.inverse_kinematics(x, q) != IkStatus::kOk) return 1;
  Vec3 x_fk = Vec3::Zero();
  if (model.forward_kinematics(Vec3(q[0], q[3], q[6]), x_fk, {}) != FkStatus::kConverged) return 2;
  const double err = (x_fk - x).norm();
  reflex::joints_t j{};
  j.seq = 42;
  j.q_a_rad[0] = q[0];
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(j.getEncodedSize()));
  j.encode(buf.data(), 0, static_cast<int>(buf.size()));
  reflex::joints_t back{};
  if (back.decode(buf.data(), 0, static_cast<int>(buf.size())) < 0 || back.seq != 42) return 3;
  // The shipped configs are installed beside the package.
  if (!std::ifstream(std::string(REFLEX_DATA_DIR) + "/config/robots/imes_bench.yaml")) return 4;
  std::printf("use_reflex: IK -> FK error %.3g m, joints_t round trip seq %lld, data in %s\n", err,
              static_cast<long long>(back.seq), REFLEX_DATA_DIR);
  return err < 1e-9 ? 0 : 5;
}
