// A counting replacement of the global operator new / delete, for the tests that check that a
// real-time path allocates nothing. The replacement is global: include this header in exactly one
// source file of a test executable (each such check is its own executable), then read
// reflex::test::allocations() around the code under test.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>
#include <vector>

namespace reflex::test {
inline std::atomic<long> g_allocations{0};
// Calls of any operator new so far in this process.
inline long allocations() { return g_allocations.load(); }
// The calls counted for `new std::vector<double>(100)` (the object and its buffer, 2): each test's
// first case checks it, so that an allocation check that cannot fail is noticed.
inline long allocations_of_a_new_vector() {
  const long before = allocations();
  auto* v = new std::vector<double>(100);
  delete v;
  return allocations() - before;
}
}  // namespace reflex::test

void* operator new(std::size_t n) {
  ++reflex::test::g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, std::align_val_t a) {
  ++reflex::test::g_allocations;
  const auto al = static_cast<std::size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;  // size: a multiple of al
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
