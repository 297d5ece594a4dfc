// Config field tables. A config struct lists its keys once, in a function
//   template <class V> void visit_fields(V& v, Struct& c);
// giving per key its name, unit, bounds and a one-line description (the default is the struct's
// member initialiser). Visitors walk that one list to read a file (reflex::config::FieldReader),
// validate (Validator), write YAML (YamlWriter) and write the key reference (ReferenceWriter) --
// in the spirit of Drake's Serialize(). Adding a key is one line there. Cross-field rules (a
// method list and its thresholds, say) stay in the struct's own validate function, after the
// table's checks. Start-up only: these allocate and throw, never in the 1 kHz loop.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace reflex::core::fields {

// Allowed values of a number: lo..hi, either end open or closed (infinite: unbounded).
struct Bounds {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false, hi_open = false;
};
inline Bounds any() { return {}; }
inline Bounds closed(double lo, double hi) { return {lo, hi, false, false}; }          // [lo, hi]
inline Bounds open_closed(double lo, double hi) { return {lo, hi, true, false}; }      // (lo, hi]
inline Bounds open(double lo, double hi) { return {lo, hi, true, true}; }              // (lo, hi)
inline Bounds above(double lo) { return {lo, std::numeric_limits<double>::infinity(), true, false}; }
inline Bounds at_least(double lo) { return {lo, std::numeric_limits<double>::infinity(), false, false}; }

struct Meta {
  const char* unit;  // "s", "m/s", "-" (dimensionless), "" (not a number)
  Bounds bounds;     // of the number, or of each element of a list
  const char* doc;   // one line: what it does (the reference and the written YAML show it)
  std::size_t max_items = 0;  // lists: at most this many elements (0: no limit)
  bool scalar_ok = false;     // lists: a single number stands for a list of one
  bool name_items = true;     // lists: an error names the element (key[i]); false: the list
};

// An enumeration's YAML spelling, e.g. {{"stop", SafetyMode::kStop}, {"retract", ...}}.
template <class E>
using Choices = std::initializer_list<std::pair<const char*, E>>;

// "%.6g" when that reads back exactly, else the shortest exact form (written files round-trip).
std::string number(double v);
bool within(const Bounds& b, double v);
// "a number in (0, 10]", "a finite number > 0", "an integer in [1, 1e+09]".
std::string expected(const Bounds& b, bool integer);
// "(0, 10]", "> 0", "any" for the reference table.
std::string bounds_text(const Bounds& b);

// Checks every key's bounds; throws std::invalid_argument "<what>: key '<path>': expected ..., got ...".
class Validator {
 public:
  static constexpr bool kWrites = false;
  explicit Validator(std::string what) : what_(std::move(what)) {}
  void field(const char* key, const double& v, const Meta& m) { check(key, v, m, false); }
  void field(const char* key, const std::int64_t& v, const Meta& m) {
    check(key, static_cast<double>(v), m, true);
  }
  void field(const char* key, const int& v, const Meta& m) { check(key, v, m, true); }
  void field(const char*, const bool&, const Meta&) {}
  void field(const char*, const std::string&, const Meta&) {}  // rules: the struct's validate
  void field(const char* key, const std::vector<std::string>& v, const Meta& m) { count(key, v.size(), m); }
  void field(const char* key, const std::vector<double>& v, const Meta& m) {
    count(key, v.size(), m);
    for (std::size_t i = 0; i < v.size(); ++i)
      check(m.name_items ? (std::string(key) + "[" + std::to_string(i) + "]").c_str() : key, v[i], m, false);
  }
  template <int N>
  void field(const char* key, const Eigen::Matrix<double, N, 1>& v, const Meta& m) {
    // a component is named (q_pose[1]); a list's or a map entry's elements are not
    for (int i = 0; i < N; ++i) check((std::string(key) + "[" + std::to_string(i) + "]").c_str(), v[i], m, false);
  }
  template <int N>
  void field(const char* key, const std::map<std::string, Eigen::Matrix<double, N, 1>>& v, const Meta& m) {
    for (const auto& [name, x] : v)
      for (int i = 0; i < N; ++i) check((std::string(key) + "." + name).c_str(), x[i], m, false);
  }
  template <class E>
  void choice(const char* key, const E& v, Choices<E> options, const Meta&) {
    std::string names;
    for (const auto& o : options) {
      if (o.second == v) return;
      names += (names.empty() ? "" : " | ") + std::string(o.first);
    }
    fail(key, names, "a value outside them (" + std::to_string(static_cast<int>(v)) + ")");
  }
  template <class F>
  void group(const char* key, const char*, F&& visit) {
    const std::string saved = prefix_;
    prefix_ = path(key) + ".";
    visit(*this);
    prefix_ = saved;
  }
  [[noreturn]] void fail(const char* key, const std::string& expected, const std::string& actual) const;

 private:
  std::string path(const char* key) const { return prefix_ + key; }
  void check(const char* key, double v, const Meta& m, bool integer) const;
  void count(const char* key, std::size_t n, const Meta& m) const;
  std::string what_, prefix_;
};

// YAML text: "key: value  # [unit] doc", groups as nested mappings.
class YamlWriter {
 public:
  static constexpr bool kWrites = false;
  std::string str() const { return os_.str(); }
  void field(const char* key, const double& v, const Meta& m) { line(key, number(v), m); }
  void field(const char* key, const std::int64_t& v, const Meta& m) { line(key, std::to_string(v), m); }
  void field(const char* key, const int& v, const Meta& m) { line(key, std::to_string(v), m); }
  void field(const char* key, const bool& v, const Meta& m) { line(key, v ? "true" : "false", m); }
  void field(const char* key, const std::string& v, const Meta& m) { line(key, v, m); }
  void field(const char* key, const std::vector<std::string>& v, const Meta& m) {
    std::string s;
    for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
    line(key, "[" + s + "]", m);
  }
  void field(const char* key, const std::vector<double>& v, const Meta& m) { line(key, list(v.data(), v.size()), m); }
  template <int N>
  void field(const char* key, const Eigen::Matrix<double, N, 1>& v, const Meta& m) {
    line(key, list(v.data(), N), m);
  }
  template <int N>
  void field(const char* key, const std::map<std::string, Eigen::Matrix<double, N, 1>>& v, const Meta& m) {
    line(key, "", m);
    for (const auto& [name, x] : v) os_ << pad_ << "  " << name << ": " << list(x.data(), N) << "\n";
  }
  template <class E>
  void choice(const char* key, const E& v, Choices<E> options, const Meta& m) {
    for (const auto& o : options)
      if (o.second == v) return line(key, o.first, m);
  }
  template <class F>
  void group(const char* key, const char* doc, F&& visit) {
    os_ << pad_ << key << ":" << (doc && *doc ? std::string("  # ") + doc : "") << "\n";
    const std::string saved = pad_;
    pad_ += "  ";
    visit(*this);
    pad_ = saved;
  }

 private:
  static std::string list(const double* v, std::size_t n);
  void line(const char* key, const std::string& value, const Meta& m);
  std::ostringstream os_;
  std::string pad_;
};

// The key reference: one Markdown table row per key (key, unit, default, allowed, meaning).
class ReferenceWriter {
 public:
  static constexpr bool kWrites = false;
  std::string str() const { return os_.str(); }
  void field(const char* key, const double& v, const Meta& m) { row(key, number(v), m, bounds_text(m.bounds)); }
  void field(const char* key, const std::int64_t& v, const Meta& m) {
    row(key, std::to_string(v), m, bounds_text(m.bounds) + ", integer");
  }
  void field(const char* key, const int& v, const Meta& m) {
    row(key, std::to_string(v), m, bounds_text(m.bounds) + ", integer");
  }
  void field(const char* key, const bool& v, const Meta& m) { row(key, v ? "true" : "false", m, "true, false"); }
  void field(const char* key, const std::string& v, const Meta& m) { row(key, v, m, "see meaning"); }
  void field(const char* key, const std::vector<std::string>& v, const Meta& m) {
    YamlWriter w;
    w.field(key, v, m);
    row(key, value_of(w.str()), m, "list");
  }
  void field(const char* key, const std::vector<double>& v, const Meta& m) {
    YamlWriter w;
    w.field(key, v, m);
    row(key, value_of(w.str()), m,
        "list" + (m.max_items ? " of at most " + std::to_string(m.max_items) : std::string()) +
            ", each " + bounds_text(m.bounds));
  }
  template <int N>
  void field(const char* key, const Eigen::Matrix<double, N, 1>& v, const Meta& m) {
    YamlWriter w;
    w.field(key, v, m);
    row(key, value_of(w.str()), m, std::to_string(N) + " numbers, each " + bounds_text(m.bounds));
  }
  template <int N>
  void field(const char* key, const std::map<std::string, Eigen::Matrix<double, N, 1>>& v, const Meta& m) {
    std::string d;
    for (const auto& [name, x] : v) {
      YamlWriter w;
      w.field(name.c_str(), x, m);
      d += (d.empty() ? "" : "; ") + name + " " + value_of(w.str());
    }
    row(key, d, m, "map of " + std::to_string(N) + " numbers, each " + bounds_text(m.bounds));
  }
  template <class E>
  void choice(const char* key, const E& v, Choices<E> options, const Meta& m) {
    std::string names, def;
    for (const auto& o : options) {
      names += (names.empty() ? "" : " \\| ") + std::string(o.first);
      if (o.second == v) def = o.first;
    }
    row(key, def, m, names);
  }
  template <class F>
  void group(const char* key, const char*, F&& visit) {
    const std::string saved = prefix_;
    prefix_ += std::string(key) + ".";
    visit(*this);
    prefix_ = saved;
  }

 private:
  static std::string value_of(const std::string& yaml_line);
  void row(const char* key, const std::string& def, const Meta& m, const std::string& allowed);
  std::ostringstream os_;
  std::string prefix_;
};

// A key whose file value is a conversion of the member (deg in the file, rad in the struct, say):
// every visitor sees to_file(x); a reading visitor (V::kWrites) stores from_file(file value) when
// the file gave one.
// Bounds and the reference are in the file's units.
template <class V, class T, class ToFile, class FromFile>
void mapped(V& v, const char* key, T& x, ToFile to_file, FromFile from_file, const Meta& m) {
  auto f = to_file(x);
  if constexpr (V::kWrites) {
    const auto before = f;
    v.field(key, f, m);
    if (!(f == before)) x = from_file(f);  // a default stays exact (no round trip through the file's units)
  } else {
    v.field(key, f, m);
  }
}
// file = member / scale (e.g. scale kDegToRad: the file in deg, the member in rad).
template <class V, class T>
void scaled(V& v, const char* key, T& x, double scale, const Meta& m) {
  mapped(
      v, key, x, [scale](const T& a) { return T(a / scale); }, [scale](const T& f) { return T(f * scale); }, m);
}
// Per component (a pose vector in m, m, deg).
template <class V, int N>
void scaled_each(V& v, const char* key, Eigen::Matrix<double, N, 1>& x, const Eigen::Matrix<double, N, 1>& scale,
                 const Meta& m) {
  using Vec = Eigen::Matrix<double, N, 1>;
  mapped(
      v, key, x, [&scale](const Vec& a) { return Vec(a.cwiseQuotient(scale)); },
      [&scale](const Vec& f) { return Vec(f.cwiseProduct(scale)); }, m);
}

// Header of a ReferenceWriter table.
std::string reference_header();

// Convenience: the YAML text and reference rows of a struct with a visit_fields overload.
template <class C>
std::string to_yaml(const C& c) {
  YamlWriter w;
  visit_fields(w, const_cast<C&>(c));  // writers only read
  return w.str();
}
template <class C>
std::string reference(const C& c) {
  ReferenceWriter w;
  visit_fields(w, const_cast<C&>(c));
  return w.str();
}
template <class C>
void validate(const C& c, const std::string& what) {
  Validator v(what);
  visit_fields(v, const_cast<C&>(c));  // the validator only reads
}

}  // namespace reflex::core::fields
