#include "server/lcm_subscribe.h"

#include <cstdlib>
#include <new>

// The allocation budget of a decode (DecodeMessage): while one runs on this thread, every
// ::operator new counts against it and one beyond it throws std::bad_alloc. Replacing the global
// operator new is allowed by the standard; this one is libstdc++'s (malloc, the new-handler loop)
// plus the check, and it is linked only into programs that decode messages (this file).
namespace {
thread_local std::size_t* t_decode_budget = nullptr;
}  // namespace

namespace insat::service::internal {
DecodeBudget::DecodeBudget(std::size_t bytes) : left_(bytes), outer_(t_decode_budget) { t_decode_budget = &left_; }
DecodeBudget::~DecodeBudget() { t_decode_budget = outer_; }
}  // namespace insat::service::internal

void* operator new(std::size_t size) {
  if (std::size_t* left = t_decode_budget) {
    if (size > *left) throw std::bad_alloc();
    *left -= size;
  }
  for (;;) {
    if (void* p = std::malloc(size ? size : 1)) return p;
    std::new_handler handler = std::get_new_handler();
    if (!handler) throw std::bad_alloc();
    handler();
  }
}
// The whole unaligned family, so that every new pairs with its delete (malloc / free); the aligned
// forms stay the library's, paired among themselves.
void* operator new[](std::size_t size) { return ::operator new(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return ::operator new(size);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept { return ::operator new(size, std::nothrow); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
