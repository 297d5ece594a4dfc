// Message contracts: every type round-trips through encode/decode, and truncated or foreign
// buffers fail to decode cleanly (negative return, no crash, no exception escaping), as do
// lying string lengths and array counts (the decoders are mended at build time).
#include <catch2/catch.hpp>

#include <vector>

#include "reflex/contact_t.hpp"
#include "reflex/imu_t.hpp"
#include "reflex/joints_t.hpp"
#include "reflex/reset_t.hpp"
#include "reflex/safety_cmd_t.hpp"
#include "reflex/state_t.hpp"
#include "reflex/status_t.hpp"
#include "reflex/truth_t.hpp"
#include "reflex/wrench_t.hpp"
#include "lcm_layout.h"

namespace {

template <class T>
std::vector<uint8_t> encode(const T& m) {
  std::vector<uint8_t> buf(m.getEncodedSize());
  REQUIRE(m.encode(buf.data(), 0, static_cast<int>(buf.size())) == static_cast<int>(buf.size()));
  return buf;
}

template <class T>
int try_decode(const std::vector<uint8_t>& buf, size_t len, T& out) {
  try {
    return out.decode(buf.data(), 0, static_cast<int>(len));
  } catch (...) {
    return -1000;  // an exception is also a clean failure for handlers using service::decode
  }
}

template <class T, class Foreign>
void check_type(const T& m, const Foreign& foreign) {
  const auto buf = encode(m);
  T back;
  REQUIRE(try_decode(buf, buf.size(), back) == static_cast<int>(buf.size()));
  CHECK(encode(back) == buf);  // identical re-encoding
  for (size_t len = 0; len < buf.size(); ++len) {
    T t;
    CHECK(try_decode(buf, len, t) < 0);
  }
  const auto fb = encode(foreign);
  T t;
  CHECK(try_decode(fb, fb.size(), t) < 0);  // fingerprint mismatch
}

}  // namespace

TEST_CASE("every message type round-trips and rejects truncated or foreign data", "[lcmtypes]") {
  reflex::joints_t j{};
  j.utime = 1000; j.seq = 1; j.publish_mono_us = 5;
  for (int i = 0; i < 3; ++i) { j.q_a_rad[i] = 0.1 * i; j.qd_a_radps[i] = -i; j.tau_m_Nm[i] = 2.5 * i; }
  reflex::imu_t imu{};
  imu.utime = 2000; imu.f_S_mps2[2] = 9.81; imu.omega_S_radps[0] = 0.01;
  reflex::state_t s{};
  s.utime = 3000; s.answers_seq = 3; s.n_states = 9; s.p_diag.assign(9, 0.1); s.observable = true;
  s.x_E[2] = 0.2; s.xdd_ekf[0] = 1.5; s.obs_min_sv = 0.3;
  reflex::wrench_t w{};
  w.utime = 4000; w.n_methods = 2;
  w.methods.resize(2);
  w.methods[0].method = "direct_ekf"; w.methods[0].wrench[0] = 8.0; w.methods[0].exceeded[0] = true;
  w.methods[1].method = "mo_k135"; w.methods[1].threshold[2] = 2.6;
  reflex::contact_t c{};
  c.method = "direct_ekf"; c.body = "chain2_link1"; c.contact_class = "collision"; c.axis = 1;
  reflex::safety_cmd_t cmd{};
  cmd.mode = reflex::safety_cmd_t::RETRACT; cmd.reason = "contact"; cmd.direction[0] = 1; cmd.latched = true;
  reflex::reset_t r{};
  r.operator_name = "op"; r.reason = "cleared";
  reflex::status_t st{};
  st.service = "estimator"; st.state = reflex::status_t::STALE; st.n_counters = 2;
  st.counter_names = {"samples", "gaps"}; st.counter_values = {10, 1};
  reflex::truth_t t{};
  t.n_bodies = 2; t.bodies = {"platform", "chain1_link2"}; t.contact_force_n = 12.0;

  check_type(j, imu);
  check_type(imu, j);
  check_type(s, j);
  check_type(w, s);
  check_type(c, w);
  check_type(cmd, c);
  check_type(r, cmd);
  check_type(st, r);
  check_type(t, st);
  check_type(w.methods[0], t);
}

namespace {

// Sets each string length of m's encoding to 0, -1, INT32_MIN and one past the buffer, and each
// array count to -1 and its minimum: decode() must return -1 (not throw, not read past the end).
template <class T>
void check_lying_lengths(const T& m, std::size_t n_fields) {
  const std::vector<uint8_t> enc = reflex::lcm_layout::encode(m);
  bool ok = false;
  const auto fields = reflex::lcm_layout::length_fields<T>(enc, ok);
  REQUIRE(ok);  // tests/lcmtypes/lcm_layout.h matches the .lcm
  REQUIRE(fields.size() == n_fields);
  for (const auto& f : fields) {
    const auto left = static_cast<std::int64_t>(enc.size() - f.offset - f.width);
    const std::vector<std::int64_t> bad =
        f.width == 4 ? std::vector<std::int64_t>{INT32_MIN, 0, -1, left + 1}
                     : std::vector<std::int64_t>{-1, f.width == 2 ? INT16_MIN : INT8_MIN};
    for (std::int64_t v : bad) {
      std::vector<uint8_t> b = enc;
      reflex::lcm_layout::write_be(b.data() + f.offset, f.width, v);
      T t;
      INFO(T::getTypeName() << ": " << (f.width == 4 ? "string length " : "array count ") << v
                            << " at byte " << f.offset);
      CHECK(try_decode(b, b.size(), t) == -1);
    }
  }
}

}  // namespace

TEST_CASE("lying string lengths and array counts are rejected by every decoder", "[lcmtypes]") {
  // lcm-gen 1.5.3 alone: a string length of 0 or -1 throws out of decode() and 0x80000000 reads
  // 2 GB (SIGSEGV); a negative count throws. lcmtypes/mend_lcm_decoders.cmake adds the checks.
  reflex::state_t s{};
  s.n_states = 9;
  s.p_diag.assign(9, 0.5);
  check_lying_lengths(s, 1);
  reflex::wrench_entry_t e{};
  e.method = "direct_ekf";
  check_lying_lengths(e, 1);
  reflex::wrench_t w{};
  w.n_methods = 2;
  w.methods = {e, e};
  w.methods[1].method = "";
  check_lying_lengths(w, 3);
  reflex::contact_t c{};
  c.method = "mo_k135"; c.body = "platform"; c.contact_class = "collision";
  check_lying_lengths(c, 3);
  reflex::safety_cmd_t cmd{};
  cmd.reason = "contact";
  check_lying_lengths(cmd, 1);
  reflex::reset_t r{};
  r.operator_name = "op"; r.reason = "cleared";
  check_lying_lengths(r, 2);
  reflex::status_t st{};
  st.service = "safety"; st.detail = "ok"; st.n_counters = 2;
  st.counter_names = {"samples", ""}; st.counter_values = {10, 1};
  check_lying_lengths(st, 5);
  reflex::truth_t t{};
  t.n_bodies = 1; t.bodies = {"chain1_link2"};
  check_lying_lengths(t, 2);
}
