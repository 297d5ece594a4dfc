// Kernel-side channel filter for LCM's udpm transport.
//
// udpm sends every channel to every process on the multicast group. LCM drops the channels a
// process has not subscribed to in its receive thread, but only after the kernel has queued the
// datagram and woken that thread: on the 1 kHz pipeline every message wakes every process, and on
// one CPU those wake-ups sit on the critical path (docs/design.md, "Kernel channel filter").
// A classic BPF socket filter on the process's udpm receive socket drops them in the kernel
// instead. The transport stays plain udpm: lcm-spy, lcm-logger and any other LCM tool still see
// every channel, since they attach no filter.
//
// The filter fails open: anything that is not a short LCM message (fragments, foreign datagrams),
// or is too short to compare, is passed on to LCM as before. It is built from the channels
// subscribed through service::subscribe, so a subscription cannot be forgotten in it.
#pragma once

#include <linux/filter.h>

#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

namespace reflex::service {

// Marks `lcm`, made for `url` ("" = $LCM_DEFAULT_URL, then LCM's default), for kernel-side channel
// filtering (make_lcm does this), before its first subscription: group sockets already open then
// (e.g. inherited across exec) are never taken for its own. No effect for non-udpm URLs or with
// REFLEX_LCM_FILTER=0.
// The mark holds until forget_channel_filter, which must run before `lcm` is destroyed (make_lcm's
// deleter does it), so that a later instance at the same address is not taken for this one.
void enable_channel_filter(lcm::LCM& lcm, const std::string& url);
void forget_channel_filter(const lcm::LCM& lcm);

// Widens the filter of `lcm` (if enabled) to `channel`, after lcm.subscribe(channel) succeeded.
// A channel that is not a plain name (an LCM regex) turns the filter off for this instance.
// Throws std::runtime_error if the socket's filter cannot be changed (a subscription would
// otherwise be dropped silently).
void widen_channel_filter(lcm::LCM& lcm, const std::string& channel);

// service::subscribe (runtime.h) subscribes and widens the filter; services subscribe through it.

// The filtered receive socket of `lcm`, or -1 (no filter). For diagnostics and tests.
int channel_filter_fd(const lcm::LCM& lcm);

// One line for logs: the filtered channels and the socket, or why there is no filter.
std::string channel_filter_note(const lcm::LCM& lcm);

// The classic BPF program that passes short LCM messages of `channels` (and everything that is
// not a short LCM message) and drops the rest. Offsets count from the UDP header, as the kernel
// runs UDP socket filters. Exposed for tests.
std::vector<sock_filter> channel_filter_program(const std::vector<std::string>& channels);

}  // namespace reflex::service
