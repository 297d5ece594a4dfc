// Thin-process runtime shared by the services: common flags, monotonic clock, an LCM poll loop,
// and the status publisher. Services stay thin: parse config, subscribe, call core, publish.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "reflex/channels.h"
#include "reflex/config/yaml_reader.h"
#include "reflex/core/robot_config.h"
#include "reflex/service/auth.h"
#include "reflex/service/cli.h"
#include "reflex/service/channel_filter.h"
#include "reflex/status_t.hpp"

namespace reflex::service {

// [us] CLOCK_MONOTONIC.
std::int64_t mono_us();

// Channel names: namespace channel (kJoints, kImu, ...) is generated from lcmtypes/channels.txt,
// the one list (reflex/channels.h).

// [messages] LCM subscriber queue on the 1 kHz sample channels (Subscription::setQueueCapacity).
// LCM's default (30) drops samples when a busy machine delays a realtime service by > 30 ms;
// 1000 holds a second of samples (the services' own staleness checks then decide).
inline constexpr int kSampleQueueCapacity = 1000;
// [bytes] kernel receive buffer the services ask for on udpm (LCM's recv_buf_size, capped by
// net.core.rmem_max; LCM warns when it gets less). The default 212992 B holds ~250 datagrams: a
// service descheduled for 20 ms while a lockstep bridge runs ahead at 5 samples/ms lost hundreds
// of samples in the kernel, before LCM's queue (kSampleQueueCapacity) ever saw them.
inline constexpr int kReceiveBufferBytes = 4 * 1024 * 1024;
// `url` with recv_buf_size=kReceiveBufferBytes added when it is udpm and names none (an empty url:
// LCM_DEFAULT_URL, else LCM's default udpm URL). Other providers pass unchanged.
std::string with_receive_buffer(const std::string& url);

// Flags every service takes, in the grammar of every program (cli.h: --flag VALUE or
// --flag=VALUE; --help with the exit codes, --version; a bad flag exits 2).
struct CommonFlags {
  std::string lcm_url;       // --lcm-url; empty: LCM_DEFAULT_URL, then LCM's default
  std::string config_path;   // --config FILE (service config YAML)
  std::string robot_path;    // --robot FILE (robot description YAML)
  std::string keys_path;     // --keys FILE (deployment key file); empty: $REFLEX_KEYS
  std::vector<std::string> sets;  // --set dotted.key=value (repeatable)
  double max_runtime_s = 0;  // --max-runtime S: exit 0 after S seconds of wall time (0: forever)
  std::vector<std::pair<std::string, std::string>> extra;  // service-specific --key value
};

struct FlagSpec {
  std::string name;     // without leading dashes, e.g. "mode"
  std::string meta;     // e.g. "lockstep|realtime"
  std::string help;
  bool has_value = true;
};

// "0.4.0 (git <describe>)": the project version and the commit the build was configured at
// (cli::version_string).
const char* version_string();

// Parses argv (--help and --version print and exit 0). `extra_flags` lists the service-specific
// flags (stored in CommonFlags::extra). A word that is not a flag is a usage error unless
// `sub_commands` (then it is stored as an extra entry named "").
CommonFlags parse_flags(int argc, char** argv, const std::string& program,
                        const std::string& description, const std::vector<FlagSpec>& extra_flags,
                        bool sub_commands = false);
// The same with the program's own flags bound by `add_flags` (cli::Parser::text etc. into the
// program's variables) instead of CommonFlags::extra.
CommonFlags parse_flags(int argc, char** argv, const std::string& program, const std::string& description,
                        const std::function<void(cli::Parser&)>& add_flags);
// --config-reference: the service prints its config file's keys (core/fields.h ReferenceWriter
// rows under a table header) and exits 0. Services list it among their extra flags.
extern const FlagSpec kConfigReferenceFlag;
// If --config-reference was given: prints the table (rows: fields::reference(Config{})) and exits 0.
void maybe_print_config_reference(const CommonFlags& f, const std::string& rows);
// Looks up a service-specific flag value ("" if absent).
std::string flag_value(const CommonFlags& f, const std::string& name, const std::string& def = "");

// A relative path that does not exist from the working directory is tried below $REFLEX_DATA_DIR,
// then below the install prefix's share/reflex (the program in <prefix>/bin), then below
// source_dir (the repository root of a build tree), so the shipped config/... paths work from
// anywhere, installed or not.
std::string resolve_path(const std::string& p, const std::string& source_dir);
// <prefix>/share/reflex for the running program in <prefix>/bin ("" if it cannot be read).
std::string installed_data_dir();
// resolve_path(p), or resolve_path(fallback) when no path was given: a service's --config and
// --robot with their defaults.
std::string resolve_or(const std::string& p, const std::string& fallback, const std::string& source_dir);
// The robot the estimator and the detector assume: --robot FILE, default
// config/robots/imes_bench.yaml (resolve_or). Throws config::ConfigError.
core::RobotConfig model_robot_from_flag(const std::string& robot_flag, const std::string& source_dir);

// Runs `load` (the start-up reading of config files); a config::ConfigError it throws is printed
// as "PROGRAM: config error: ..." and exits 2 (cli::load_or_exit).
template <class F>
auto load_or_exit(const std::string& program, F&& load) -> decltype(load()) {
  return cli::load_or_exit<config::ConfigError>(program, std::forward<F>(load));
}

// Creates the LCM instance for the URL (or LCM_DEFAULT_URL); exits with a clear message if bad.
// The instance is marked for the kernel-side channel filter (channel_filter.h): subscribe through
// service::subscribe. The deleter unregisters it.
struct LcmDeleter {
  void operator()(lcm::LCM* lcm) const;
};
using LcmPtr = std::unique_ptr<lcm::LCM, LcmDeleter>;
LcmPtr make_lcm(const std::string& url, const std::string& program);
// The service processes' LCM: as above, and every message it sends is signed as `self`, every
// subscription accepts only authenticated messages from the channel's source (auth.h). Keys come
// from --keys, else $REFLEX_KEYS; without a key file it exits 2 (a service never runs
// unauthenticated on a network), except on memq:// (in-process, nobody else can publish).
LcmPtr make_lcm(const CommonFlags& flags, const std::string& program, Source self);

// The authenticator of `lcm` (nullptr: this instance neither signs nor verifies).
Authenticator* authenticator(const lcm::LCM& lcm);
// Makes `lcm` sign and verify with `auth` (make_lcm(flags, ...) does this); before its first
// subscription. For peers that are not services (tests, benchmarks, drivers). The entry goes when
// the instance is destroyed through LcmDeleter, or with forget_authenticator.
void attach_authenticator(const lcm::LCM& lcm, std::unique_ptr<Authenticator> auth);
void forget_authenticator(const lcm::LCM& lcm);

namespace detail {
template <class H>
struct AuthedHandler {
  Authenticator* auth;
  int slot;
  H* obj;
  void (H::*fn)(const lcm::ReceiveBuffer*, const std::string&);
  static void dispatch(const lcm::ReceiveBuffer* rb, const std::string& ch, AuthedHandler* h) {
    std::size_t len = 0;
    Source src = Source::kNone;
    if (h->auth->verify(h->slot, static_cast<const std::uint8_t*>(rb->data), rb->data_size,
                        mono_us(), &len, &src) != Authenticator::kOk)
      return;  // dropped and counted; the handler never sees it
    lcm::ReceiveBuffer r = *rb;
    r.data_size = static_cast<std::uint32_t>(len);
    SourceScope scope(src);
    (h->obj->*h->fn)(&r, ch);
  }
};
// Keeps a subscription's trampoline context alive as long as the instance (start-up only).
void keep_alive(const lcm::LCM& lcm, std::shared_ptr<void> ctx);
}  // namespace detail

// In a REFLEX_STATUS handler: the status names the service that signed it (true as well on an
// instance that does not authenticate). Any service may publish status, but only its own.
inline bool status_is_from(const std::string& service_name) {
  const Source s = current_source();
  return s == Source::kNone || service_name == source_name(s);
}

// lcm.subscribe with the kernel channel filter widened to the channel and, on an authenticating
// instance, verification in front of the handler. Services subscribe through this only.
template <class H>
lcm::Subscription* subscribe(lcm::LCM& lcm, const std::string& channel,
                             void (H::*handler)(const lcm::ReceiveBuffer*, const std::string&),
                             H* obj) {
  lcm::Subscription* s = nullptr;
  if (Authenticator* a = authenticator(lcm)) {
    auto ctx = std::make_shared<detail::AuthedHandler<H>>(
        detail::AuthedHandler<H>{a, a->channel_slot(channel), obj, handler});
    s = lcm.subscribeFunction(channel, &detail::AuthedHandler<H>::dispatch, ctx.get());
    detail::keep_alive(lcm, ctx);
  } else {
    s = lcm.subscribe(channel, handler, obj);
  }
  if (s) widen_channel_filter(lcm, channel);
  return s;
}

// Status message with named counters; publish() stamps seq/publish time.
class StatusPublisher {
 public:
  StatusPublisher(lcm::LCM& lcm, std::string service);
  // Counter slot index; call at start-up only (allocates).
  int add_counter(const std::string& name);
  void inc(int idx, std::int64_t by = 1) { msg_.counter_values[idx] += by; }
  void set_counter(int idx, std::int64_t v) { msg_.counter_values[idx] = v; }
  std::int64_t counter(int idx) const { return msg_.counter_values[idx]; }
  void set_state(std::int8_t state, const std::string& detail);
  std::int8_t state() const { return msg_.state; }
  void cycle_time(double us);
  void overrun() { ++msg_.overruns; }
  void set_utime(std::int64_t utime) { msg_.utime = utime; }
  // Publishes now.
  void publish();
  // A state change publishes at once. The periodic publication (period_us since the last one) is
  // only marked due: publish_if_due() sends it when the service is idle, so that it stays off the
  // sample's critical path (a status message wakes the detector and safety, which subscribe to
  // it). Overdue by a second period (no idle moment, e.g. a lockstep run at full speed), it is
  // published here.
  void maybe_publish(std::int64_t now_mono_us, std::int64_t period_us = 100000);
  // Call when the service's poll timed out (nothing in flight): sends a due periodic status.
  void publish_if_due();
  // [us] Poll timeout for the main loop: short while a status is due, so that an idle gap (a
  // realtime sample chain takes well under 1 ms) is noticed; otherwise the given timeout.
  std::int64_t idle_wait_us(std::int64_t timeout_us) const {
    return due_ && timeout_us > kIdleProbeUs ? kIdleProbeUs : timeout_us;
  }
  static constexpr std::int64_t kIdleProbeUs = 200;
  const reflex::status_t& msg() const { return msg_; }

 private:
  void sync_auth();
  lcm::LCM& lcm_;
  reflex::status_t msg_;
  std::vector<std::uint8_t> buf_;
  Authenticator* auth_ = nullptr;  // its counters and note go into every status
  int c_auth_ = -1;                // first of the auth_<verdict> counters
  std::size_t detail_len_ = 0;     // length of the service's own detail (the auth note follows)
  std::uint64_t note_version_ = 0; // of the auth note last published
  std::int64_t last_pub_us_ = 0;
  bool dirty_ = true;
  bool due_ = false;
};

// Waits up to timeout_us for LCM traffic and dispatches it. Returns false on an LCM error.
// handled (optional): whether a message was dispatched (false: the wait timed out).
bool poll(lcm::LCM& lcm, std::int64_t timeout_us, bool* handled = nullptr);

// Installs SIGINT/SIGTERM handlers that set a flag; stop_requested() reads it.
void install_signal_handlers();
bool stop_requested();
// Sets the same flag as the signal handlers (async-signal-safe). The flag is process-wide and
// stays set: every later stop_requested() is true.
void request_stop();

// Encodes msg into buf, which grows only when too small (the 1 kHz path does not allocate once
// warm; lcm::LCM::publish(channel, &msg) allocates a buffer per call), and publishes it.
// False if encoding or sending failed.
// On an authenticating instance the message is signed (auth.h trailer). Every publication of a
// service goes through here.
template <class T>
bool publish_encoded(lcm::LCM& lcm, const char* channel, const T& msg, std::vector<std::uint8_t>& buf) {
  const int need = msg.getEncodedSize();
  if (need < 0) return false;
  const std::size_t room = static_cast<std::size_t>(need) + kTrailerBytes;
  if (room > buf.size()) buf.resize(room * 2);
  const int len = msg.encode(buf.data(), 0, static_cast<int>(buf.size()));
  if (len < 0) return false;
  std::size_t n = static_cast<std::size_t>(len);
  if (Authenticator* a = authenticator(lcm)) n = a->sign(channel, buf.data(), n);
  return lcm.publish(channel, buf.data(), static_cast<unsigned>(n)) == 0;
}

// Decodes an LCM message safely: false (no exception escapes) on truncated or foreign data.
template <class T>
bool decode(const lcm::ReceiveBuffer* rbuf, T& out) {
  try {
    return out.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) >= 0;
  } catch (...) {
    return false;
  }
}

}  // namespace reflex::service
