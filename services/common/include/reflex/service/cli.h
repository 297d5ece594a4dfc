// The command-line grammar of every reflex program (services, reflex-calib, the checks, the
// benchmarks): `--flag value` and `--flag=value` alike, `--help` (the flags and the exit codes),
// `--version`, and one table of exit codes. Pure C++ (no LCM), so that the offline tools link it
// without the transport. Why our own parser and not CLI11: docs/design.md, "Command line".
#pragma once

#include <functional>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <vector>

namespace reflex::cli {

// The exit codes of every program (printed by every --help).
enum Exit : int {
  kOk = 0,           // done: the run ended as asked, the check passed
  kFailure = 1,      // the work ran and failed: a check failed, a lockstep answer timed out, the
                     // input could not be calibrated, the output could not be written
  kUsage = 2,        // refused before any work: a bad flag or value, a missing or invalid config,
                     // robot, scenario, hardware or key file
  kUnavailable = 3,  // the transport could not be opened or failed while running: LCM, the
                     // EtherCAT bus, a network interface
};
// The table above as --help prints it ("Exit codes:\n  0  ...").
std::string exit_code_help();

// "0.4.0 (git <describe>)": the project version and the commit the build was configured at.
const char* version_string();

// A bad command line (unknown flag, missing or malformed value, missing required flag).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Number parsing with the flag in the message ("--rate 'x': expected a number in [0, 10]").
double to_number(const std::string& flag, const std::string& v, double lo, double hi);
long long to_integer(const std::string& flag, const std::string& v, long long lo, long long hi);

// Runs `load` (the start-up reading of config files); an exception of type E (config::ConfigError)
// it throws is printed as "PROGRAM: config error: ..." and exits kUsage, as in every program.
[[noreturn]] void config_error_exit(const std::string& program, const std::exception& e);
template <class E, class F>
auto load_or_exit(const std::string& program, F&& load) -> decltype(load()) {
  try {
    return load();
  } catch (const E& e) {
    config_error_exit(program, e);
  }
}

class Parser {
 public:
  // program: the name --version prints ("reflex-calib"); command: a sub-command the usage line
  // names after it ("imu"), or empty. description: the paragraph under the usage line.
  Parser(std::string program, std::string description, std::string command = "");

  // --name VALUE (the last one given counts).
  Parser& text(const std::string& name, const std::string& meta, const std::string& help,
               std::string* out);
  // --name VALUE, repeatable: every value in order.
  Parser& list(const std::string& name, const std::string& meta, const std::string& help,
               std::vector<std::string>* out);
  // --name X: a number in [lo, hi].
  Parser& number(const std::string& name, const std::string& meta, const std::string& help,
                 double* out, double lo, double hi);
  // --name N: a whole number in [lo, hi].
  Parser& integer(const std::string& name, const std::string& meta, const std::string& help,
                  long long* out, long long lo, long long hi);
  // --name (no value): sets *out to true.
  Parser& option(const std::string& name, const std::string& help, bool* out);
  // --name VALUE handed to `set`, which throws UsageError on a bad value.
  Parser& custom(const std::string& name, const std::string& meta, const std::string& help,
                 std::function<void(const std::string&)> set, bool has_value = true);
  // Words that are not flags, in order (without this, a word is a usage error).
  Parser& positional(const std::string& meta, std::function<void(const std::string&)> take);
  // Text printed after the flags in --help (defaults, examples).
  Parser& epilog(std::string text);

  enum class Outcome { kRun, kDone };
  // Parses argv[first..argc). --help / -h and --version print to `out` and return kDone (the
  // program exits 0); a bad command line throws UsageError. Values may start with '-'.
  Outcome parse(int argc, const char* const* argv, std::ostream& out, int first = 1) const;
  // The mains' form: --help / --version exit 0, a UsageError is printed ("PROG: msg (see
  // --help)") and exits kUsage.
  void parse_or_exit(int argc, const char* const* argv, int first = 1) const;
  std::string usage() const;
  const std::string& program() const { return program_; }

 private:
  struct Flag {
    std::string name, meta, help;
    bool has_value;
    std::function<void(const std::string&)> set;
  };
  Parser& add(Flag f);
  std::string program_, command_, description_, epilog_, positional_meta_;
  std::vector<Flag> flags_;
  std::function<void(const std::string&)> positional_;
};

}  // namespace reflex::cli
