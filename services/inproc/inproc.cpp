#include "inproc.h"

#include <time.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "detector_node.h"
#include "detector_yaml.h"
#include "estimator_node.h"
#include "record.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/service/runtime.h"
#include "safety_node.h"
#include "safety_yaml.h"

namespace reflex::inproc {

namespace {

std::string resolve(const std::string& p, const char* fallback, const std::string& source_dir) {
  return service::resolve_path(p.empty() ? std::string(fallback) : p, source_dir);
}

std::int64_t clock_us(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

// Wraps every dispatch: the first subscription (before any node's) records the message and starts
// its clock; the last one (after every node's) ticks the nodes that subscribe to the channel, as
// each service's run_loop ticks after every message it handled, and books the handler time.
struct Dispatch {
  record::LogWriter* log = nullptr;
  bool log_failed = false;
  int log_errno = 0;
  estimator::EstimatorNode* est = nullptr;
  detector::DetectorNode* det = nullptr;
  safety::SafetyNode* saf = nullptr;
  std::vector<ChannelCost> channels;
  std::int64_t events = 0;
  std::int64_t t0 = 0;
  int cur = -1;

  int index(const std::string& ch) {
    for (std::size_t i = 0; i < channels.size(); ++i)
      if (channels[i].channel == ch) return static_cast<int>(i);
    channels.push_back(ChannelCost{ch, 0, 0.0});  // a new channel: once per channel and run
    return static_cast<int>(channels.size()) - 1;
  }

  static void first(const lcm::ReceiveBuffer* rb, const std::string& ch, Dispatch* d) {
    d->t0 = service::mono_us();
    d->cur = d->index(ch);
    ++d->events;
    if (d->log && !d->log_failed) {
      record::Message m;
      m.channel = ch;
      m.data = static_cast<const std::uint8_t*>(rb->data);
      m.size = rb->data_size;
      m.utime = clock_us(CLOCK_REALTIME);  // as a logger's receive time (not used by the analysis)
      if (!d->log->append(m)) {
        d->log_failed = true;
        d->log_errno = errno;
      }
    }
  }

  // What StatusPublisher::publish() would send now (same seq, stamp), into the log only.
  void record_exit(const service::StatusPublisher& s) {
    reflex::status_t m = s.msg();
    m.publish_mono_us = service::mono_us();
    const int n = m.getEncodedSize();
    if (n < 0) return;
    exit_buf.resize(static_cast<std::size_t>(n));
    if (m.encode(exit_buf.data(), 0, n) != n) return;
    lcm::ReceiveBuffer rb{};
    rb.data = exit_buf.data();
    rb.data_size = static_cast<std::uint32_t>(n);
    first(&rb, service::channel::kStatus, this);
    cur = -1;
  }
  std::vector<std::uint8_t> exit_buf;

  static void last(const lcm::ReceiveBuffer*, const std::string& ch, Dispatch* d) {
    namespace c = service::channel;
    const std::int64_t now = service::mono_us();
    const bool joints = ch == c::kJoints, status = ch == c::kStatus, state = ch == c::kState;
    if (joints || ch == c::kImu) d->est->tick(now);
    if (state || status) d->det->tick(now);
    if (joints || state || status || ch == c::kWrench || ch == c::kContact || ch == c::kReset) {
      // The tick never judges a wall budget here: with one thread nothing can be waiting for
      // another stage while this runs, so a budget past due only measures a host pause (the
      // handlers still check their budgets with the real clock, as in the service). It also keeps
      // SafetyNode::tick from draining the LCM queue from inside a handler.
      const std::int64_t due = d->saf->wake_deadline_us();
      d->saf->tick(now < due ? now : due - 1, 0);
    }
    if (d->cur >= 0) {
      ChannelCost& cc = d->channels[static_cast<std::size_t>(d->cur)];
      ++cc.messages;
      cc.handlers_us += static_cast<double>(service::mono_us() - d->t0);
    }
    d->cur = -1;
  }
};

void drain(lcm::LCM& lcm) {
  while (lcm.handleTimeout(0) > 0) {
  }
}

}  // namespace

Options load_options(const Files& f, const std::string& src) {
  if (f.scenario.empty()) throw std::runtime_error("no scenario file given (--scenario FILE)");
  Options o;
  o.bridge.lockstep = true;
  o.bridge.max_runtime_s = f.max_runtime_s;
  o.bridge.program = "reflex-inproc";
  o.bridge.scenario = bridge::load_scenario(service::resolve_path(f.scenario, src), f.scenario_sets);
  const std::string sim_robot = !f.sim_robot.empty() ? f.sim_robot
                                : !o.bridge.scenario.robot.empty() ? o.bridge.scenario.robot
                                                                   : "config/robots/imes_bench_sim.yaml";
  o.bridge.robot = reflex::robot::load_true_robot(service::resolve_path(sim_robot, src));  // sim.imu: the mounting
  o.model_robot = config::load_robot(resolve(f.model_robot, "config/robots/imes_bench.yaml", src));
  o.estimator = estimator::load_estimator_config(resolve(f.estimator_config, "config/estimator.yaml", src),
                                                 f.estimator_sets);
  o.detector = detector::load_detector_config(resolve(f.detector_config, "config/detector.yaml", src),
                                              f.detector_sets);
  o.safety = safety::load_safety_config(resolve(f.safety_config, "config/safety.yaml", src), f.safety_sets);
  o.log_path = f.log_path;
  return o;
}

double Result::bridge_own_us() const {
  double handlers = 0.0;
  for (const auto& c : channels) handlers += c.handlers_us;
  return samples ? (wall_s * 1e6 - handlers) / static_cast<double>(samples) : 0.0;
}

Result run(const Options& opt) {
  if (!opt.bridge.lockstep) throw std::runtime_error("inproc runs lockstep only");
  Result res;
  // No key file: memq is in-process, nobody else can publish (service::make_lcm allows it).
  service::LcmPtr lcm = service::make_lcm("memq://", "reflex-inproc");
  Dispatch d;
  // First subscription: sees each message before any node does. Unbounded queue (0).
  lcm->subscribeFunction(".*", &Dispatch::first, &d)->setQueueCapacity(0);
  // In the pipeline's order; each node subscribes in its constructor, as in its process.
  estimator::EstimatorNode est(*lcm, opt.model_robot, opt.estimator);
  const core::Model det_model(opt.model_robot);
  detector::DetectorNode det(*lcm, det_model, opt.detector);
  safety::SafetyNode saf(*lcm, opt.safety, /*lockstep=*/true);
  bridge::Bridge br(opt.bridge, *lcm);
  d.est = &est;
  d.det = &det;
  d.saf = &saf;
  lcm->subscribeFunction(".*", &Dispatch::last, &d)->setQueueCapacity(0);
  // The log once start-up has passed (a refused trajectory leaves no file); nothing is published
  // before the statuses below.
  std::unique_ptr<record::LogWriter> log;
  const std::string partial = opt.log_path + ".partial";
  if (!opt.log_path.empty()) {
    log = std::make_unique<record::LogWriter>();
    if (!log->open(partial))
      throw std::runtime_error("cannot create " + partial + ": " + std::strerror(errno));
    d.log = log.get();
  }

  // The services' start-up statuses, before the bridge starts (the launcher starts it last).
  const std::int64_t w0 = service::mono_us();
  const std::int64_t c0 = clock_us(CLOCK_PROCESS_CPUTIME_ID);
  est.tick(w0);
  det.status().publish();
  saf.status().publish();
  res.exit_code = br.run();
  // What the run left queued (the bridge's last status and what it causes), then each service's
  // status on exit, as its main() publishes it when the launcher stops them all at once: recorded,
  // not dispatched (a stopping service handles nobody's exit status; dispatched, the detector
  // answered the estimator's "stopped" with a new status of its own after its own exit status).
  drain(*lcm);
  est.status().set_state(reflex::status_t::STOPPED, "stopped");
  det.status().set_state(reflex::status_t::STOPPED, "stopped");
  for (service::StatusPublisher* s : {&est.status(), &det.status(), &saf.status()}) d.record_exit(*s);
  res.wall_s = 1e-6 * static_cast<double>(service::mono_us() - w0);
  res.cpu_s = 1e-6 * static_cast<double>(clock_us(CLOCK_PROCESS_CPUTIME_ID) - c0);
  res.channels = d.channels;
  res.events = d.events;
  for (const auto& c : d.channels)
    if (c.channel == service::channel::kJoints) res.samples = c.messages;
  res.sample_s = 1e-3 * static_cast<double>(res.samples);

  if (log) {
    const bool closed = log->close();
    res.log_bytes = log->bytes();
    if (d.log_failed) {
      res.log_error = "writing " + partial + ": " + std::strerror(d.log_errno);
    } else if (!closed) {
      res.log_error = "closing " + partial + ": " + std::strerror(errno);
    } else if (std::rename(partial.c_str(), opt.log_path.c_str()) != 0) {
      res.log_error = "rename " + partial + " -> " + opt.log_path + ": " + std::strerror(errno);
    } else {
      res.log_complete = true;
    }
  }
  return res;
}

namespace {
std::string json_str(const std::string& s) {
  std::string o = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') {
      o += '\\';
      o += ch;
    } else if (static_cast<unsigned char>(ch) < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", ch);
      o += b;
    } else {
      o += ch;
    }
  }
  return o + "\"";
}
}  // namespace

std::string stats_json(const Result& r, const std::string& log_path) {
  std::ostringstream js;
  js.precision(12);
  js << "{\n  \"transport\": \"inproc\",\n  \"file\": " << json_str(log_path)
     << ",\n  \"complete_file\": " << (r.log_complete ? "true" : "false");
  if (!r.log_error.empty()) js << ",\n  \"error\": " << json_str(r.log_error);
  js << ",\n  \"events\": " << r.events << ",\n  \"bytes\": " << r.log_bytes
     << ",\n  \"samples\": " << r.samples << ",\n  \"sample_s\": " << r.sample_s
     << ",\n  \"wall_s\": " << r.wall_s << ",\n  \"cpu_s\": " << r.cpu_s
     << ",\n  \"realtime_factor\": " << r.realtime_factor()
     << ",\n  \"bridge_own_us_per_sample\": " << r.bridge_own_us() << ",\n  \"channels\": {";
  bool first = true;
  for (const auto& c : r.channels) {
    js << (first ? "\n    " : ",\n    ") << json_str(c.channel) << ": " << c.messages;
    first = false;
  }
  js << (first ? "}" : "\n  }") << ",\n  \"handlers_us_per_sample\": {";
  first = true;
  for (const auto& c : r.channels) {
    js << (first ? "\n    " : ",\n    ") << json_str(c.channel) << ": " << r.per_sample_us(c);
    first = false;
  }
  js << (first ? "}" : "\n  }") << "\n}\n";
  return js.str();
}

}  // namespace reflex::inproc
