// GCC 12's UBSan checks the wrong pointer in a call through a pointer to member whose object and
// member pointer are both read through another pointer: `(s->handler->*s->method)(1)` reports
// "member access within null pointer of type 'struct S'" (or a misaligned address, or an invalid
// vptr, whatever the register holds) although s is valid; with recovery on, the vptr check loads
// through that pointer and crashes. clang 14 is clean. LCM 1.3's member-function subscription
// dispatches exactly so (lcm-cpp-impl.hpp:88), hence server/lcm_subscribe.h.
//
//   g++ -O0 -g -fsanitize=undefined -fno-sanitize-recover=undefined gcc_pmf_member_access.cc && ./a.out
//     gcc_pmf_member_access.cc:27:9: runtime error: member access within null pointer of type 'struct S'
//   clang++-14 -O0 -g -fsanitize=undefined gcc_pmf_member_access.cc && ./a.out     prints n=1
//
// Not built by the project: it documents the reason for server/lcm_subscribe.h.
#include <cstdio>

struct Base {
  virtual ~Base() {}
};
struct H {
  int n = 0;
  void On(int) { ++n; }
};
struct S : Base {
  H* handler;
  void (H::*method)(int);
  static void Dispatch(void* user_data) {
    S* s = static_cast<S*>(user_data);
    (s->handler->*s->method)(1);
  }
};

int main() {
  H h;
  S* s = new S;
  s->handler = &h;
  s->method = &H::On;
  void (*volatile dispatch)(void*) = &S::Dispatch;  // as a C library would call it back
  dispatch(s);
  std::printf("n=%d\n", h.n);
  delete s;
  return h.n == 1 ? 0 : 1;
}
