#include "reflex/service/cli.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <sstream>

namespace reflex::cli {

const char* version_string() { return REFLEX_VERSION " (git " REFLEX_GIT ")"; }

std::string exit_code_help() {
  return "Exit codes:\n"
         "  0  done (the run ended as asked, the check passed)\n"
         "  1  the work ran and failed (a check failed, an answer timed out, the input could not be\n"
         "     used, the output could not be written)\n"
         "  2  refused before any work: a bad flag or value, a missing or invalid config file\n"
         "  3  the transport could not be opened or failed (LCM, EtherCAT bus or interface)\n";
}

namespace {
std::string range(double lo, double hi) {
  std::ostringstream os;
  os << "[" << lo << ", " << hi << "]";
  return os.str();
}
}  // namespace

double to_number(const std::string& flag, const std::string& v, double lo, double hi) {
  char* end = nullptr;
  errno = 0;
  const double d = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || errno != 0 || !std::isfinite(d) || d < lo || d > hi)
    throw UsageError("--" + flag + " '" + v + "': expected a number in " + range(lo, hi));
  return d;
}

long long to_integer(const std::string& flag, const std::string& v, long long lo, long long hi) {
  char* end = nullptr;
  errno = 0;
  const long long n = std::strtoll(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || errno != 0 || n < lo || n > hi)
    throw UsageError("--" + flag + " '" + v + "': expected a whole number in [" + std::to_string(lo) +
                     ", " + std::to_string(hi) + "]");
  return n;
}

void config_error_exit(const std::string& program, const std::exception& e) {
  std::cerr << program << ": config error: " << e.what() << "\n";
  std::exit(kUsage);
}

Parser::Parser(std::string program, std::string description, std::string command)
    : program_(std::move(program)), command_(std::move(command)), description_(std::move(description)) {}

Parser& Parser::add(Flag f) {
  flags_.push_back(std::move(f));
  return *this;
}

Parser& Parser::text(const std::string& name, const std::string& meta, const std::string& help,
                     std::string* out) {
  return add({name, meta, help, true, [out](const std::string& v) { *out = v; }});
}

Parser& Parser::list(const std::string& name, const std::string& meta, const std::string& help,
                     std::vector<std::string>* out) {
  return add({name, meta, help, true, [out](const std::string& v) { out->push_back(v); }});
}

Parser& Parser::number(const std::string& name, const std::string& meta, const std::string& help,
                       double* out, double lo, double hi) {
  return add({name, meta, help, true, [=](const std::string& v) { *out = to_number(name, v, lo, hi); }});
}

Parser& Parser::integer(const std::string& name, const std::string& meta, const std::string& help,
                        long long* out, long long lo, long long hi) {
  return add({name, meta, help, true, [=](const std::string& v) { *out = to_integer(name, v, lo, hi); }});
}

Parser& Parser::option(const std::string& name, const std::string& help, bool* out) {
  return add({name, "", help, false, [out](const std::string&) { *out = true; }});
}

Parser& Parser::custom(const std::string& name, const std::string& meta, const std::string& help,
                       std::function<void(const std::string&)> set, bool has_value) {
  return add({name, meta, help, has_value, std::move(set)});
}

Parser& Parser::positional(const std::string& meta, std::function<void(const std::string&)> take) {
  positional_meta_ = meta;
  positional_ = std::move(take);
  return *this;
}

Parser& Parser::epilog(std::string text) {
  epilog_ = std::move(text);
  return *this;
}

std::string Parser::usage() const {
  std::ostringstream os;
  const std::string cmd = program_ + (command_.empty() ? "" : " " + command_);
  os << "Usage: " << cmd << " [options]" << (positional_ ? " " + positional_meta_ : "") << "\n\n";
  if (!description_.empty()) os << description_ << "\n\n";
  os << "Options (--flag VALUE and --flag=VALUE alike):\n";
  auto row = [&](std::string left, const std::string& help) {
    if (left.size() < 24) left.resize(24, ' ');
    os << "  " << left << " " << help << "\n";
  };
  row("--help", "this text");
  row("--version", "the version and the commit it was built from");
  for (const auto& f : flags_) row("--" + f.name + (f.has_value ? " " + f.meta : ""), f.help);
  if (!epilog_.empty()) os << "\n" << epilog_ << (epilog_.back() == '\n' ? "" : "\n");
  os << "\n" << exit_code_help();
  return os.str();
}

Parser::Outcome Parser::parse(int argc, const char* const* argv, std::ostream& out, int first) const {
  for (int i = first; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      out << usage();
      return Outcome::kDone;
    }
    if (a == "--version") {
      out << program_ << " " << version_string() << "\n";
      return Outcome::kDone;
    }
    if (a.rfind("--", 0) != 0 || a == "--") {
      if (!positional_) throw UsageError("unexpected argument '" + a + "'");
      positional_(a);
      continue;
    }
    // --name=value: the value is everything after the first '=' (a --set KEY=VALUE keeps its own).
    std::string inline_value;
    const auto eq = a.find('=');
    const bool has_inline = eq != std::string::npos;
    if (has_inline) {
      inline_value = a.substr(eq + 1);
      a.resize(eq);
    }
    const std::string name = a.substr(2);
    const Flag* flag = nullptr;
    for (const auto& f : flags_)
      if (f.name == name) flag = &f;
    if (!flag) throw UsageError("unknown flag '" + a + "'");
    if (!flag->has_value) {
      if (has_inline) throw UsageError("flag " + a + " takes no value, got '" + inline_value + "'");
      flag->set("");
      continue;
    }
    if (!has_inline && i + 1 >= argc) throw UsageError("flag " + a + " needs a value");
    flag->set(has_inline ? inline_value : std::string(argv[++i]));
  }
  return Outcome::kRun;
}

void Parser::parse_or_exit(int argc, const char* const* argv, int first) const {
  try {
    if (parse(argc, argv, std::cout, first) == Outcome::kDone) std::exit(kOk);
  } catch (const UsageError& e) {
    std::cerr << program_ << (command_.empty() ? "" : " " + command_) << ": " << e.what()
              << " (see --help)\n";
    std::exit(kUsage);
  }
}

}  // namespace reflex::cli
