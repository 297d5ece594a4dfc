// Strict YAML reading on top of config structs with defaults: every key is checked for type and
// range, unknown keys are rejected, and every error names file, key, expected and actual value.
// Used at start-up only (exceptions are fine here, never in the 1 kHz loop).
#pragma once

#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <yaml-cpp/yaml.h>

namespace reflex::config {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Loads a YAML file; a missing, unreadable or unparsable file, a directory or any other
// non-regular file throws ConfigError naming it.
YAML::Node load_file(const std::string& path);

// Applies `dotted.key=value` overrides (value in YAML syntax) onto a mapping node.
// Throws ConfigError on a malformed override.
void apply_override(YAML::Node& root, const std::string& assignment, const std::string& origin);

// Reader over one mapping. Tracks which keys were read; finish() rejects the rest.
class Reader {
 public:
  Reader(YAML::Node node, std::string file, std::string prefix = "");

  bool has(const std::string& key) const;

  // Read `key` into out if present (keeps the default otherwise); required=true makes it mandatory.
  void get(const std::string& key, double& out, bool required = false);
  void get(const std::string& key, int& out, bool required = false);
  void get(const std::string& key, std::int64_t& out, bool required = false);
  void get(const std::string& key, bool& out, bool required = false);
  void get(const std::string& key, std::string& out, bool required = false);
  void get(const std::string& key, std::vector<double>& out, bool required = false);
  void get(const std::string& key, std::vector<std::string>& out, bool required = false);
  template <int N>
  void get(const std::string& key, Eigen::Matrix<double, N, 1>& out, bool required = false) {
    std::vector<double> v;
    if (!has(key)) { if (required) missing(key); used_.insert(key); return; }
    get(key, v, true);
    if (static_cast<int>(v.size()) != N)
      fail(key, "a list of " + std::to_string(N) + " numbers",
           "a list of " + std::to_string(v.size()));
    for (int i = 0; i < N; ++i) out[i] = v[i];
  }

  // Range checks after reading (messages name the key and both bounds).
  void check_positive(const std::string& key, double v) const;
  void check_nonnegative(const std::string& key, double v) const;
  void check_range(const std::string& key, double v, double lo, double hi) const;
  void check_one_of(const std::string& key, const std::string& v,
                    const std::vector<std::string>& allowed) const;
  // check_range on every element (a fixed-size vector or std::vector), named key[i].
  template <class V>
  void check_each(const std::string& key, const V& v, double lo, double hi) const {
    for (int i = 0; i < static_cast<int>(v.size()); ++i)
      check_range(key + "[" + std::to_string(i) + "]", static_cast<double>(v[i]), lo, hi);
  }
  // get() followed by its check, for the common read-and-bound pair.
  template <class T>
  void get_positive(const std::string& key, T& out, bool required = false) {
    get(key, out, required);
    check_positive(key, static_cast<double>(out));
  }
  template <class T>
  void get_nonnegative(const std::string& key, T& out, bool required = false) {
    get(key, out, required);
    check_nonnegative(key, static_cast<double>(out));
  }
  template <class T>
  void get_range(const std::string& key, T& out, double lo, double hi, bool required = false) {
    get(key, out, required);
    check_range(key, static_cast<double>(out), lo, hi);
  }

  // Sub-mapping (must be a map if present); an absent key gives an empty reader.
  Reader child(const std::string& key);
  // Sequence of mappings under key (empty if absent).
  std::vector<Reader> children(const std::string& key);

  // Marks a key as read when it was parsed by hand through node().
  void mark_used(const std::string& key) { used_.insert(key); }

  // Rejects every key that was not read.
  void finish() const;

  [[noreturn]] void fail(const std::string& key, const std::string& expected,
                         const std::string& actual) const;
  [[noreturn]] void missing(const std::string& key) const;

  const std::string& file() const { return file_; }
  std::string path(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  YAML::Node node() const { return node_; }

 private:
  std::string describe(const YAML::Node& n) const;
  YAML::Node node_;
  std::string file_;
  std::string prefix_;
  std::set<std::string> used_;
};

// A service's config file (empty path: all defaults) with `--set` overrides applied, as a Reader
// whose messages name the file ("(defaults)" without one).
Reader load_service_config(const std::string& path, const std::vector<std::string>& sets);


}  // namespace reflex::config
