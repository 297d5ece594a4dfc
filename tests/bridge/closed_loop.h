// Closed loop without LCM for the in-process bridge tests: controller + simulated bench along the
// scenario's trajectory, always RUN.
#pragma once

#include <memory>

#include "bridge.h"

namespace reflex::bridge::test {

struct ClosedLoop {
  core::RobotConfig robot;
  ScenarioConfig sc;
  core::Model model;
  std::unique_ptr<core::Trajectory> traj;
  core::Controller ctrl;
  Sim sim;
  ClosedLoop(const core::RobotConfig& r, const ScenarioConfig& s)
      : robot(r),
        sc(s),
        model(simulated_model_config(robot)),
        traj(make_trajectory(sc, model)),
        ctrl(model, sc.controller),
        sim(robot, sc.sim, sc.obstacle, traj->start()) {}
  // Runs n samples; f(k, ref, truth) after each.
  template <class F>
  void run(long n, F f) {
    core::Workspace ws;
    core::TrajectorySample ref;
    SampleTruth tr;
    for (long k = 0; k < n; ++k) {
      core::Vec3 x, xd, tau;
      sim.platform_state(x, xd);
      traj->eval(k * 1e-3, ref);
      ctrl.compute(x, xd, ref, ws, tau);
      sim.step(tau, tr);
      f(k, ref, tr);
    }
  }
};

}  // namespace reflex::bridge::test
