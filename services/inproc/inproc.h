// The whole pipeline in one process and one thread ("inproc" transport, docs/design.md): the same
// node classes the four services run (bridge::Bridge, estimator::EstimatorNode,
// detector::DetectorNode, safety::SafetyNode) on one lcm::LCM("memq://"), in lockstep. memq
// queues every publication in one FIFO and the bridge's lockstep poll dispatches it, so each
// message reaches its subscribers in publish order and the bridge steps sample k+1 only after
// the safety answered sample k, as over udpm, without sockets, processes or a network namespace.
// Every message is recorded into a standard LCM log (the lcm-logger format, reflex::record's
// LogWriter) in dispatch order, which is publish order.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "bridge.h"
#include "estimator_yaml.h"
#include "reflex/core/detector.h"
#include "reflex/core/model.h"
#include "reflex/core/safety.h"

namespace reflex::inproc {

// What a run is made of; load_options() builds it from the files the services read.
struct Options {
  bridge::BridgeOptions bridge;       // scenario + the true robot (bridge.lockstep must be true)
  core::RobotConfig model_robot;      // the robot the estimator and detector assume
  estimator::ServiceConfig estimator;
  core::DetectorConfig detector;
  core::SafetyConfig safety;
  std::string log_path;               // LCM log to write ("": none); written as PATH.partial, renamed at the end
};

// The files and overrides of one run, as the services take them (relative paths resolve below
// $REFLEX_DATA_DIR / the install prefix / source_dir, service::resolve_path).
struct Files {
  std::string scenario;                       // required
  std::vector<std::string> scenario_sets;     // the bridge's --set
  std::string sim_robot;                      // the bridge's --robot ("": the scenario's robot)
  std::string model_robot;                    // estimator / detector --robot ("": config/robots/imes_bench.yaml)
  std::string estimator_config, detector_config, safety_config;  // "": config/<service>.yaml
  std::vector<std::string> estimator_sets, detector_sets, safety_sets;
  std::string log_path;
  double max_runtime_s = 0.0;                 // [s] wall; 0: none
};

// Loads every config as the services' main()s do. Throws config::ConfigError (file, key, what).
Options load_options(const Files& f, const std::string& source_dir);

// Messages and handler time of one channel: the wall time from a message's dispatch to the end of
// all its handlers (recording included), i.e. the cost of the nodes that subscribe to it.
struct ChannelCost {
  std::string channel;
  std::int64_t messages = 0;
  double handlers_us = 0.0;  // [us] total
};

struct Result {
  int exit_code = 0;               // the bridge's: 0 done, 1 lockstep answer timeout
  std::int64_t samples = 0;        // REFLEX_JOINTS messages (one per sample)
  double sample_s = 0.0;           // [s] sample time simulated (samples * 1 ms)
  double wall_s = 0.0;             // [s] wall time of the run loop (start-up and log close excluded)
  double cpu_s = 0.0;              // [s] process CPU time over the same span
  std::int64_t events = 0;         // messages dispatched (= recorded when logging)
  std::int64_t log_bytes = 0;
  bool log_complete = false;       // the log was closed and renamed to log_path
  std::string log_error;           // why not ("" if fine or no log)
  std::vector<ChannelCost> channels;  // in order of first appearance
  double realtime_factor() const { return wall_s > 0 ? sample_s / wall_s : 0.0; }
  // [us] per sample: all handlers of the channel
  double per_sample_us(const ChannelCost& c) const { return samples ? c.handlers_us / samples : 0.0; }
  // [us] per sample outside any handler: the bridge's own sample (controller, MuJoCo, sensor
  // models, encoding) and the LCM queue.
  double bridge_own_us() const;
};

// Runs the scenario to its end. Throws std::runtime_error / config::ConfigError on start-up errors
// (e.g. a trajectory the bridge refuses) and when the log cannot be opened.
Result run(const Options& opt);

// The run's counters as JSON (the recorder's stats file: events, bytes, channels, and what only
// inproc has: transport, samples, wall_s, realtime_factor, per-channel handler time).
std::string stats_json(const Result& r, const std::string& log_path);

}  // namespace reflex::inproc
