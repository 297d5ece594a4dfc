#include "reflex/config/yaml_reader.h"

#include <cmath>
#include <filesystem>
#include <sstream>
#include <system_error>

namespace reflex::config {

YAML::Node load_file(const std::string& path) {
  // yaml-cpp opens a directory and then throws std::ios_base::failure from inside the parser
  // (uncaught: abort); refuse anything but a regular file first.
  namespace fs = std::filesystem;
  if (path.empty()) throw ConfigError("(empty path): cannot open file: no file name given");
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) throw ConfigError(path + ": cannot open file: no such file");
  if (fs::is_directory(st)) throw ConfigError(path + ": cannot open file: is a directory, not a YAML file");
  if (!fs::is_regular_file(st)) throw ConfigError(path + ": cannot open file: not a regular file");
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw ConfigError(path + ": cannot open file");
  } catch (const YAML::Exception& e) {
    throw ConfigError(path + ": YAML syntax error: " + e.what());
  } catch (const std::exception& e) {
    throw ConfigError(path + ": cannot read file: " + e.what());
  }
}

void apply_override(YAML::Node& root, const std::string& assignment, const std::string& origin) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError(origin + ": override '" + assignment + "': expected dotted.key=value");
  const std::string key = assignment.substr(0, eq);
  YAML::Node value;
  try {
    value = YAML::Load(assignment.substr(eq + 1));
  } catch (const YAML::Exception& e) {
    throw ConfigError(origin + ": override '" + assignment + "': value is not valid YAML: " + e.what());
  }
  // Walk the dotted path; create maps where missing (the strict Reader rejects unknown keys).
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string part; std::getline(ss, part, '.');) {
    if (part.empty()) throw ConfigError(origin + ": override '" + assignment + "': empty key part");
    parts.push_back(part);
  }
  std::vector<YAML::Node> chain{root};
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node cur = chain.back();
    if (cur[parts[i]] && !cur[parts[i]].IsMap())
      throw ConfigError(origin + ": override '" + assignment + "': '" + parts[i] +
                        "' is not a mapping");
    chain.push_back(cur[parts[i]]);
  }
  chain.back()[parts.back()] = value;
}

Reader::Reader(YAML::Node node, std::string file, std::string prefix)
    : node_(std::move(node)), file_(std::move(file)), prefix_(std::move(prefix)) {
  if (node_ && !node_.IsNull() && !node_.IsMap())
    throw ConfigError(file_ + ": " + (prefix_.empty() ? std::string("top level") : prefix_) +
                      ": expected a mapping, got " + describe(node_));
}

std::string Reader::describe(const YAML::Node& n) const {
  if (!n) return "nothing";
  if (n.IsNull()) return "null";
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list of " + std::to_string(n.size());
  if (n.IsMap()) return "a mapping";
  return "?";
}

bool Reader::has(const std::string& key) const { return node_ && node_.IsMap() && node_[key]; }

void Reader::fail(const std::string& key, const std::string& expected,
                  const std::string& actual) const {
  throw ConfigError(file_ + ": key '" + path(key) + "': expected " + expected + ", got " + actual);
}

void Reader::missing(const std::string& key) const {
  throw ConfigError(file_ + ": key '" + path(key) + "': required value is missing");
}

void Reader::get(const std::string& key, double& out, bool required) {
  used_.insert(key);
  if (!has(key)) { if (required) missing(key); return; }
  const YAML::Node n = node_[key];
  double v = 0;
  if (!n.IsScalar() || !YAML::convert<double>::decode(n, v)) fail(key, "a number", describe(n));
  if (!std::isfinite(v)) fail(key, "a finite number", describe(n));
  out = v;
}

void Reader::get(const std::string& key, int& out, bool required) {
  used_.insert(key);
  if (!has(key)) { if (required) missing(key); return; }
  const YAML::Node n = node_[key];
  int v = 0;
  if (!n.IsScalar() || !YAML::convert<int>::decode(n, v)) fail(key, "an integer", describe(n));
  out = v;
}

void Reader::get(const std::string& key, std::int64_t& out, bool required) {
  used_.insert(key);
  if (!has(key)) { if (required) missing(key); return; }
  const YAML::Node n = node_[key];
  long long v = 0;
  if (!n.IsScalar() || !YAML::convert<long long>::decode(n, v)) fail(key, "an integer", describe(n));
  out = v;
}

void Reader::get(const std::string& key, bool& out, bool required) {
  used_.insert(key);
  if (!has(key)) { if (required) missing(key); return; }
  const YAML::Node n = node_[key];
  bool v = false;
  if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) fail(key, "true or false", describe(n));
  out = v;
}

void Reader::get(const std::string& key, std::string& out, bool required) {
  used_.insert(key);
  if (!has(key)) { if (required) missing(key); return; }
  const YAML::Node n = node_[key];
  if (!n.IsScalar()) fail(key, "a string", describe(n));
  out = n.Scalar();
}

void Reader::get(const std::string& key, std::vector<double>& out, bool required) {
  used_.insert(key);
  if (!has(key)) { if (required) missing(key); return; }
  const YAML::Node n = node_[key];
  if (!n.IsSequence()) fail(key, "a list of numbers", describe(n));
  std::vector<double> v;
  for (size_t i = 0; i < n.size(); ++i) {
    double x = 0;
    if (!n[i].IsScalar() || !YAML::convert<double>::decode(n[i], x) || !std::isfinite(x))
      fail(key + "[" + std::to_string(i) + "]", "a finite number", describe(n[i]));
    v.push_back(x);
  }
  out = v;
}

void Reader::get(const std::string& key, std::vector<std::string>& out, bool required) {
  used_.insert(key);
  if (!has(key)) { if (required) missing(key); return; }
  const YAML::Node n = node_[key];
  if (!n.IsSequence()) fail(key, "a list of strings", describe(n));
  std::vector<std::string> v;
  for (size_t i = 0; i < n.size(); ++i) {
    if (!n[i].IsScalar()) fail(key + "[" + std::to_string(i) + "]", "a string", describe(n[i]));
    v.push_back(n[i].Scalar());
  }
  out = v;
}

namespace {
std::string num(double v) {
  std::ostringstream o;
  o.precision(10);
  o << v;
  return o.str();
}
}  // namespace

void Reader::check_positive(const std::string& key, double v) const {
  if (!(v > 0)) fail(key, "a value > 0", num(v));
}
void Reader::check_nonnegative(const std::string& key, double v) const {
  if (!(v >= 0)) fail(key, "a value >= 0", num(v));
}
void Reader::check_range(const std::string& key, double v, double lo, double hi) const {
  if (!(v >= lo && v <= hi)) fail(key, "a value in [" + num(lo) + ", " + num(hi) + "]", num(v));
}
void Reader::check_one_of(const std::string& key, const std::string& v,
                          const std::vector<std::string>& allowed) const {
  for (const auto& a : allowed)
    if (a == v) return;
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : "|") + a;
  fail(key, "one of " + list, "'" + v + "'");
}

Reader Reader::child(const std::string& key) {
  used_.insert(key);
  if (!has(key)) return Reader(YAML::Node(), file_, path(key));
  const YAML::Node n = node_[key];
  if (!n.IsMap()) fail(key, "a mapping", describe(n));
  return Reader(n, file_, path(key));
}

std::vector<Reader> Reader::children(const std::string& key) {
  used_.insert(key);
  std::vector<Reader> out;
  if (!has(key)) return out;
  const YAML::Node n = node_[key];
  if (!n.IsSequence()) fail(key, "a list of mappings", describe(n));
  for (size_t i = 0; i < n.size(); ++i) {
    const std::string p = key + "[" + std::to_string(i) + "]";
    if (!n[i].IsMap()) fail(p, "a mapping", describe(n[i]));
    out.emplace_back(n[i], file_, path(p));
  }
  return out;
}

void Reader::finish() const {
  if (!node_ || !node_.IsMap()) return;
  for (const auto& kv : node_) {
    const std::string k = kv.first.as<std::string>();
    if (!used_.count(k)) {
      std::string known;
      for (const auto& u : used_) known += (known.empty() ? "" : ", ") + u;
      throw ConfigError(file_ + ": key '" + path(k) + "': unknown key (expected one of: " + known +
                        ")");
    }
  }
}

Reader load_service_config(const std::string& path, const std::vector<std::string>& sets) {
  YAML::Node root = path.empty() ? YAML::Node(YAML::NodeType::Map) : load_file(path);
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  for (const auto& s : sets) apply_override(root, s, "--set");
  return Reader(root, path.empty() ? "(defaults)" : path);
}

}  // namespace reflex::config
