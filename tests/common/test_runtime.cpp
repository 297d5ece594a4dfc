// Service runtime: flag parsing, safe decode over memq, status counters.
#include <catch2/catch.hpp>

#include "counting_handler.h"
#include "reflex/joints_t.hpp"
#include "reflex/service/runtime.h"

using namespace reflex::service;

TEST_CASE("flags: common and service-specific values", "[runtime]") {
  const char* argv[] = {"prog", "--lcm-url", "memq://", "--set", "a.b=1", "--set=c=2",
                        "--mode", "realtime", "--config=x.yaml"};
  const CommonFlags f = parse_flags(9, const_cast<char**>(argv), "prog", "d",
                                    {{"mode", "lockstep|realtime", "timing"}});
  CHECK(f.lcm_url == "memq://");
  REQUIRE(f.sets.size() == 2);
  CHECK(f.sets[1] == "c=2");
  CHECK(flag_value(f, "mode") == "realtime");
  CHECK(f.config_path == "x.yaml");
  CHECK(flag_value(f, "missing", "dflt") == "dflt");
}

TEST_CASE("udpm URLs ask for the services' receive buffer; others pass unchanged", "[runtime]") {
  const std::string b = "recv_buf_size=" + std::to_string(kReceiveBufferBytes);
  CHECK(with_receive_buffer("udpm://239.255.76.67:7667?ttl=0") == "udpm://239.255.76.67:7667?ttl=0&" + b);
  CHECK(with_receive_buffer("udpm://239.255.76.67:7667") == "udpm://239.255.76.67:7667?" + b);
  CHECK(with_receive_buffer("udpm://1.2.3.4:5?recv_buf_size=99") == "udpm://1.2.3.4:5?recv_buf_size=99");
  CHECK(with_receive_buffer("memq://") == "memq://");
  CHECK(with_receive_buffer("tcpq://localhost:7700") == "tcpq://localhost:7700");
}

TEST_CASE("safe decode rejects garbage on a real LCM instance", "[runtime]") {
  auto lcm = make_lcm("memq://", "test");
  int good = 0, bad = 0;
  struct H {
    int* good; int* bad;
    void on(const lcm::ReceiveBuffer* rb, const std::string&) {
      reflex::joints_t j;
      (decode(rb, j) ? *good : *bad) += 1;
    }
  } h{&good, &bad};
  lcm->subscribe("REFLEX_JOINTS", &H::on, &h);
  reflex::joints_t j{};
  j.seq = 7;
  lcm->publish("REFLEX_JOINTS", &j);
  const char junk[] = "not an lcm message";
  lcm->publish("REFLEX_JOINTS", junk, sizeof junk);
  lcm->publish("REFLEX_JOINTS", junk, 3);
  for (int k = 0; k < 3; ++k) REQUIRE(poll(*lcm, 100000));
  CHECK(good == 1);
  CHECK(bad == 2);
}

TEST_CASE("status publisher counts and publishes", "[runtime]") {
  auto lcm = make_lcm("memq://", "test");
  StatusPublisher st(*lcm, "unit");
  const int a = st.add_counter("samples");
  st.inc(a, 3);
  st.set_state(reflex::status_t::OK, "running");
  st.cycle_time(12.5);
  st.cycle_time(3.0);
  CHECK(st.counter(a) == 3);
  CHECK(st.msg().cycle_time_us_max == 12.5);
  int seen = 0;
  struct H {
    int* n;
    void on(const lcm::ReceiveBuffer* rb, const std::string&) {
      reflex::status_t s;
      if (decode(rb, s) && s.service == "unit" && s.counter_values[0] == 3) ++*n;
    }
  } h{&seen};
  lcm->subscribe("REFLEX_STATUS", &H::on, &h);
  st.maybe_publish(mono_us());
  REQUIRE(poll(*lcm, 100000));
  CHECK(seen == 1);
}

TEST_CASE("status publisher: periodic status waits for an idle moment, state changes do not",
          "[runtime]") {
  auto lcm = make_lcm("memq://", "test");
  int seen = 0;
  using H = reflex::test::CountingHandler;
  H h{&seen};
  lcm->subscribe("REFLEX_STATUS", &H::on, &h);
  auto drain = [&] {
    while (lcm->handleTimeout(0) > 0) {
    }
  };
  StatusPublisher st(*lcm, "unit");
  const std::int64_t t0 = mono_us();
  st.maybe_publish(t0);  // initial state: published at once
  drain();
  REQUIRE(seen == 1);
  CHECK(st.idle_wait_us(5000) == 5000);
  const std::int64_t last = st.msg().publish_mono_us;
  st.maybe_publish(last + 150000);  // due (period 100 ms), but not sent from the sample path
  drain();
  CHECK(seen == 1);
  CHECK(st.idle_wait_us(5000) == StatusPublisher::kIdleProbeUs);
  st.publish_if_due();  // the main loop's idle moment
  drain();
  CHECK(seen == 2);
  CHECK(st.idle_wait_us(5000) == 5000);
  st.publish_if_due();  // nothing due: nothing sent
  drain();
  CHECK(seen == 2);
  // Never idle: sent once a second period has passed.
  st.maybe_publish(st.msg().publish_mono_us + 150000);
  st.maybe_publish(st.msg().publish_mono_us + 200000);
  drain();
  CHECK(seen == 3);
  // A state change goes out at once.
  st.set_state(reflex::status_t::STOPPED, "stop");
  st.maybe_publish(st.msg().publish_mono_us + 1);
  drain();
  CHECK(seen == 4);
}
