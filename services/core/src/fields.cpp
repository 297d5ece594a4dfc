#include "reflex/core/fields.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace reflex::core::fields {

std::string number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  if (std::isfinite(v) && std::strtod(buf, nullptr) != v) {
    for (int p = 7; p <= 17; ++p) {
      std::snprintf(buf, sizeof buf, "%.*g", p, v);
      if (std::strtod(buf, nullptr) == v) break;
    }
  }
  return buf;
}

bool within(const Bounds& b, double v) {
  if (!std::isfinite(v)) return false;  // no key takes NaN or infinity
  const bool lo_ok = b.lo_open ? v > b.lo : v >= b.lo;
  const bool hi_ok = b.hi_open ? v < b.hi : v <= b.hi;
  return lo_ok && hi_ok;
}

std::string bounds_text(const Bounds& b) {
  const bool lo_inf = std::isinf(b.lo), hi_inf = std::isinf(b.hi);
  if (lo_inf && hi_inf) return "any";
  if (hi_inf) return std::string(b.lo_open ? "> " : ">= ") + number(b.lo);
  if (lo_inf) return std::string(b.hi_open ? "< " : "<= ") + number(b.hi);
  return std::string(b.lo_open ? "(" : "[") + number(b.lo) + ", " + number(b.hi) + (b.hi_open ? ")" : "]");
}

std::string expected(const Bounds& b, bool integer) {
  const std::string what = integer ? "an integer" : "a number";
  const bool lo_inf = std::isinf(b.lo), hi_inf = std::isinf(b.hi);
  if (lo_inf && hi_inf) return "a finite number";
  if (lo_inf || hi_inf) return (integer ? "an integer " : "a finite number ") + bounds_text(b);
  return what + " in " + bounds_text(b);
}

void Validator::fail(const char* key, const std::string& exp, const std::string& actual) const {
  throw std::invalid_argument(what_ + ": key '" + path(key) + "': expected " + exp + ", got " + actual);
}

void Validator::check(const char* key, double v, const Meta& m, bool integer) const {
  if (!within(m.bounds, v)) fail(key, expected(m.bounds, integer), number(v));
}

void Validator::count(const char* key, std::size_t n, const Meta& m) const {
  if (m.max_items && n > m.max_items)
    fail(key, "at most " + std::to_string(m.max_items) + " items", std::to_string(n));
}

std::string YamlWriter::list(const double* v, std::size_t n) {
  std::string s = "[";
  for (std::size_t i = 0; i < n; ++i) s += (i ? ", " : "") + number(v[i]);
  return s + "]";
}

void YamlWriter::line(const char* key, const std::string& value, const Meta& m) {
  os_ << pad_ << key << ":" << (value.empty() ? "" : " " + value);
  const bool unit = m.unit && *m.unit && std::string(m.unit) != "-";
  if (unit || (m.doc && *m.doc))
    os_ << "  #" << (unit ? std::string(" [") + m.unit + "]" : "") << (m.doc && *m.doc ? std::string(" ") + m.doc : "");
  os_ << "\n";
}

std::string ReferenceWriter::value_of(const std::string& yaml_line) {
  // "key: value  # ..." -> "value"
  const std::size_t colon = yaml_line.find(": ");
  std::string v = colon == std::string::npos ? "" : yaml_line.substr(colon + 2);
  const std::size_t hash = v.find("  #");
  if (hash != std::string::npos) v.resize(hash);
  while (!v.empty() && (v.back() == '\n' || v.back() == ' ')) v.pop_back();
  return v;
}

void ReferenceWriter::row(const char* key, const std::string& def, const Meta& m, const std::string& allowed) {
  const std::string unit = m.unit && *m.unit ? m.unit : "";
  std::string doc;
  for (const char* c = m.doc ? m.doc : ""; *c; ++c) doc += *c == '|' ? std::string("\\|") : std::string(1, *c);
  os_ << "| `" << prefix_ << key << "` | " << unit << " | " << (def.empty() ? "" : "`" + def + "`") << " | "
      << allowed << " | " << doc << " |\n";
}

std::string reference_header() { return "| key | unit | default | allowed | meaning |\n|---|---|---|---|---|\n"; }

}  // namespace reflex::core::fields
