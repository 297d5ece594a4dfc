// Reads a config struct's keys from YAML through its field table (reflex/core/fields.h): types
// and unknown keys are checked here (errors name file and key), bounds by fields::Validator.
#pragma once

#include <map>
#include <string>

#include "reflex/config/yaml_reader.h"
#include "reflex/core/fields.h"

namespace reflex::config {

class FieldReader {
 public:
  static constexpr bool kWrites = true;
  explicit FieldReader(Reader& r) : r_(r) {}
  template <class T>
  void field(const char* key, T& v, const core::fields::Meta&) {
    r_.get(key, v);
  }
  void field(const char* key, std::vector<double>& v, const core::fields::Meta& m) {
    if (m.scalar_ok && r_.has(key) && r_.node()[key].IsScalar()) {
      double x = 0.0;
      r_.get(key, x, true);
      v.assign(1, x);
      return;
    }
    r_.get(key, v);
  }
  // A map of vectors: the file's entries replace or add to the defaults (the caller decides what
  // to do with defaults the file does not name).
  template <int N>
  void field(const char* key, std::map<std::string, Eigen::Matrix<double, N, 1>>& v, const core::fields::Meta&) {
    Reader t = r_.child(key);
    if (t.node() && t.node().IsMap()) {
      for (const auto& kv : t.node()) {
        const std::string name = kv.first.as<std::string>();
        Eigen::Matrix<double, N, 1> x;
        t.get(name, x, true);
        v[name] = x;
      }
    }
    t.finish();
  }
  template <class E>
  void choice(const char* key, E& v, core::fields::Choices<E> options, const core::fields::Meta&) {
    if (!r_.has(key)) {
      r_.mark_used(key);
      return;
    }
    std::string s;
    r_.get(key, s);
    std::string names;
    for (const auto& o : options) {
      if (s == o.first) {
        v = o.second;
        return;
      }
      names += (names.empty() ? "" : "|") + std::string(o.first);
    }
    r_.fail(key, "one of " + names, "'" + s + "'");
  }
  template <class F>
  void group(const char* key, const char*, F&& visit) {
    Reader c = r_.child(key);
    FieldReader sub(c);
    visit(sub);
    c.finish();
  }

 private:
  Reader& r_;
};

// Reads every key of `c`'s table from r (r.finish() is left to the caller, who may read more).
template <class C>
void read_fields(Reader& r, C& c) {
  FieldReader f(r);
  visit_fields(f, c);
}

}  // namespace reflex::config
