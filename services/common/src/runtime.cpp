#include "reflex/service/runtime.h"

#include "reflex/config/robot_yaml.h"
#include "reflex/service/cli.h"

#include <poll.h>
#include <signal.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <mutex>

namespace reflex::service {

std::int64_t mono_us() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

const char* version_string() { return cli::version_string(); }

namespace {

void add_common_flags(cli::Parser& p, CommonFlags& f) {
  p.text("lcm-url", "URL", "LCM URL (default: $LCM_DEFAULT_URL, then LCM's default udpm)", &f.lcm_url)
      .text("config", "FILE", "service configuration (YAML)", &f.config_path)
      .text("robot", "FILE", "robot description (YAML)", &f.robot_path)
      .text("keys", "FILE", "deployment key file (default: $REFLEX_KEYS; `reflex keys` makes one)", &f.keys_path)
      .list("set", "KEY=VALUE", "override a config value (dotted key, YAML value); repeatable", &f.sets)
      .number("max-runtime", "S", "exit after S seconds of wall time (0: run until signalled)",
              &f.max_runtime_s, 0.0, 1e9);
}

}  // namespace

CommonFlags parse_flags(int argc, char** argv, const std::string& program, const std::string& description,
                        const std::function<void(cli::Parser&)>& add_flags) {
  CommonFlags f;
  cli::Parser p(program, description);
  add_common_flags(p, f);
  add_flags(p);
  p.parse_or_exit(argc, argv);
  return f;
}

CommonFlags parse_flags(int argc, char** argv, const std::string& program,
                        const std::string& description, const std::vector<FlagSpec>& extra,
                        bool sub_commands) {
  CommonFlags f;
  cli::Parser p(program, description);
  add_common_flags(p, f);
  for (const auto& spec : extra)
    p.custom(spec.name, spec.meta, spec.help,
             [&f, spec](const std::string& v) { f.extra.emplace_back(spec.name, spec.has_value ? v : "1"); },
             spec.has_value);
  // A word that is not a flag (a sub-command) is passed on as an extra "" entry.
  if (sub_commands) p.positional("[COMMAND]", [&f](const std::string& w) { f.extra.emplace_back("", w); });
  p.parse_or_exit(argc, argv);
  return f;
}

std::string flag_value(const CommonFlags& f, const std::string& name, const std::string& def) {
  for (auto it = f.extra.rbegin(); it != f.extra.rend(); ++it)
    if (it->first == name) return it->second;
  return def;
}

std::string resolve_or(const std::string& p, const std::string& fallback, const std::string& source_dir) {
  return resolve_path(p.empty() ? fallback : p, source_dir);
}

core::RobotConfig model_robot_from_flag(const std::string& robot_flag, const std::string& source_dir) {
  return config::load_robot(resolve_or(robot_flag, "config/robots/imes_bench.yaml", source_dir));
}

std::string installed_data_dir() {
  // <prefix>/bin/<program> -> <prefix>/share/reflex (the install layout, docs/install.md)
  char exe[4096];
  const ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (n <= 0) return "";
  std::string dir(exe, static_cast<std::size_t>(n));
  dir = dir.substr(0, dir.rfind('/'));  // .../bin
  return dir.substr(0, dir.rfind('/')) + "/share/reflex";
}

std::string resolve_path(const std::string& p, const std::string& source_dir) {
  if (p.empty() || p[0] == '/' || access(p.c_str(), R_OK) == 0) return p;
  const char* env = std::getenv("REFLEX_DATA_DIR");
  for (const std::string& dir : {std::string(env ? env : ""), installed_data_dir(), source_dir}) {
    if (dir.empty()) continue;
    const std::string alt = dir + "/" + p;
    if (access(alt.c_str(), R_OK) == 0) return alt;
  }
  return p;
}

namespace {
struct AuthEntry {
  std::unique_ptr<Authenticator> auth;
  std::vector<std::shared_ptr<void>> contexts;
};
std::mutex g_auth_mu;
std::map<const lcm::LCM*, AuthEntry>& auth_registry() {
  static std::map<const lcm::LCM*, AuthEntry> m;
  return m;
}
}  // namespace

Authenticator* authenticator(const lcm::LCM& lcm) {
  // One lookup per message; the map holds one entry per service instance.
  std::lock_guard<std::mutex> g(g_auth_mu);
  auto& m = auth_registry();
  auto it = m.find(&lcm);
  return it == m.end() ? nullptr : it->second.auth.get();
}

void attach_authenticator(const lcm::LCM& lcm, std::unique_ptr<Authenticator> auth) {
  std::lock_guard<std::mutex> g(g_auth_mu);
  auth_registry()[&lcm].auth = std::move(auth);
}

void forget_authenticator(const lcm::LCM& lcm) {
  std::lock_guard<std::mutex> g(g_auth_mu);
  auth_registry().erase(&lcm);
}

void detail::keep_alive(const lcm::LCM& lcm, std::shared_ptr<void> ctx) {
  std::lock_guard<std::mutex> g(g_auth_mu);
  auth_registry()[&lcm].contexts.push_back(std::move(ctx));
}

void LcmDeleter::operator()(lcm::LCM* lcm) const {
  forget_channel_filter(*lcm);
  delete lcm;
  std::lock_guard<std::mutex> g(g_auth_mu);
  auth_registry().erase(lcm);
}

std::string with_receive_buffer(const std::string& url_in) {
  std::string url = url_in;
  if (url.empty()) {
    const char* env = std::getenv("LCM_DEFAULT_URL");
    url = env && *env ? env : "udpm://239.255.76.67:7667?ttl=0";  // LCM 1.5's own default
  }
  if (url.rfind("udpm://", 0) != 0 || url.find("recv_buf_size=") != std::string::npos) return url;
  url += url.find('?') == std::string::npos ? '?' : '&';
  url += "recv_buf_size=" + std::to_string(kReceiveBufferBytes);
  return url;
}

LcmPtr make_lcm(const std::string& url_in, const std::string& program) {
  const std::string url = with_receive_buffer(url_in);
  LcmPtr lcm(new lcm::LCM(url));
  if (!lcm->good()) {
    const char* env = std::getenv("LCM_DEFAULT_URL");
    std::cerr << program << ": cannot open LCM at '"
              << (url.empty() ? (env ? env : "(LCM default)") : url)
              << "' (for udpm, is there a multicast route? e.g. ip route add 224.0.0.0/4 dev lo)\n";
    std::exit(cli::kUnavailable);
  }
  enable_channel_filter(*lcm, url);
  return lcm;
}

LcmPtr make_lcm(const CommonFlags& flags, const std::string& program, Source self) {
  std::string keys = flags.keys_path;
  if (keys.empty()) {
    const char* env = std::getenv("REFLEX_KEYS");
    if (env) keys = env;
  }
  std::string url = flags.lcm_url;
  if (url.empty()) {
    const char* env = std::getenv("LCM_DEFAULT_URL");
    if (env) url = env;
  }
  std::unique_ptr<Authenticator> auth;
  if (keys.empty()) {
    if (url.rfind("memq://", 0) != 0) {
      std::cerr << program << ": no key file: pass --keys FILE or set REFLEX_KEYS (make one with "
                   "`reflex keys --out FILE`); the pipeline's messages are authenticated\n";
      std::exit(cli::kUsage);
    }
  } else {
    try {
      auth = std::make_unique<Authenticator>(load_key_file(keys), self);
    } catch (const std::exception& e) {
      std::cerr << program << ": " << e.what() << "\n";
      std::exit(cli::kUsage);
    }
  }
  LcmPtr lcm = make_lcm(flags.lcm_url, program);
  if (auth) attach_authenticator(*lcm, std::move(auth));
  return lcm;
}

StatusPublisher::StatusPublisher(lcm::LCM& lcm, std::string service)
    : lcm_(lcm), auth_(authenticator(lcm)) {
  msg_.service = std::move(service);
  msg_.state = reflex::status_t::STARTING;
  msg_.n_counters = 0;
  msg_.utime = 0;
  msg_.seq = 0;
  msg_.cycle_time_us_last = 0;
  msg_.cycle_time_us_max = 0;
  msg_.overruns = 0;
  buf_.resize(4096);
  if (auth_) {
    c_auth_ = add_counter(std::string("auth_") + Authenticator::verdict_name(Authenticator::kOk));
    for (int v = 1; v < Authenticator::kNumVerdicts; ++v)
      add_counter(std::string("auth_") + Authenticator::verdict_name(v));
    msg_.detail.reserve(512);
  }
}

void StatusPublisher::sync_auth() {
  if (!auth_) return;
  for (int v = 0; v < Authenticator::kNumVerdicts; ++v)
    msg_.counter_values[static_cast<std::size_t>(c_auth_ + v)] = auth_->count(v);
}

int StatusPublisher::add_counter(const std::string& name) {
  msg_.counter_names.push_back(name);
  msg_.counter_values.push_back(0);
  msg_.n_counters = static_cast<std::int16_t>(msg_.counter_names.size());
  return msg_.n_counters - 1;
}

void StatusPublisher::set_state(std::int8_t state, const std::string& detail) {
  if (state != msg_.state || msg_.detail.compare(0, detail_len_, detail) != 0 ||
      detail.size() != detail_len_)
    dirty_ = true;
  msg_.state = state;
  msg_.detail = detail;
  detail_len_ = detail.size();
}

void StatusPublisher::cycle_time(double us) {
  msg_.cycle_time_us_last = us;
  if (us > msg_.cycle_time_us_max) msg_.cycle_time_us_max = us;
}

void StatusPublisher::publish() {
  msg_.publish_mono_us = mono_us();
  sync_auth();
  // The service's own detail, then what authentication dropped last (a second source named).
  msg_.detail.resize(detail_len_);
  if (auth_ && !auth_->note().empty()) msg_.detail.append(detail_len_ ? "; " : "").append(auth_->note());
  publish_encoded(lcm_, channel::kStatus, msg_, buf_);
  msg_.detail.resize(detail_len_);
  ++msg_.seq;
  last_pub_us_ = msg_.publish_mono_us;
  dirty_ = false;
  due_ = false;
}

void StatusPublisher::maybe_publish(std::int64_t now, std::int64_t period_us) {
  // A new kind of rejection goes out with the next periodic status, not at once: a rogue that
  // alternates kinds would otherwise make every service publish status per datagram.
  if (auth_ && auth_->note_version() != note_version_) {
    note_version_ = auth_->note_version();
    due_ = true;
  }
  if (dirty_ || now - last_pub_us_ >= 2 * period_us) {
    publish();
  } else if (now - last_pub_us_ >= period_us) {
    due_ = true;
  }
}

void StatusPublisher::publish_if_due() {
  if (due_ || dirty_) publish();
}

bool poll(lcm::LCM& lcm, std::int64_t timeout_us, bool* handled) {
  if (handled) *handled = false;
  pollfd pfd{lcm.getFileno(), POLLIN, 0};
  if (timeout_us < 0) timeout_us = 0;
  const timespec ts{static_cast<time_t>(timeout_us / 1000000),
                    static_cast<long>((timeout_us % 1000000) * 1000)};
  const int r = ::ppoll(&pfd, 1, &ts, nullptr);
  if (r < 0) return errno == EINTR;
  if (r > 0 && (pfd.revents & POLLIN)) {
    if (handled) *handled = true;
    return lcm.handle() == 0;
  }
  return true;
}

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }
}  // namespace

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

bool stop_requested() { return g_stop.load(); }

void request_stop() { g_stop = true; }

const FlagSpec kConfigReferenceFlag{"config-reference", "",
                                    "print every key of the config file (Markdown: unit, default, allowed, meaning) and exit",
                                    false};

void maybe_print_config_reference(const CommonFlags& f, const std::string& rows) {
  if (flag_value(f, "config-reference").empty()) return;
  std::cout << "| key | unit | default | allowed | meaning |\n|---|---|---|---|---|\n" << rows;
  std::exit(0);
}

}  // namespace reflex::service
