#pragma once
// Subscribe<&Handler::Method>(lcm, channel, handler): LCM's member-function subscription without
// its pointer-to-member call.
//
// LCM 1.3's `lcm.subscribe(channel, &Handler::Method, handler)` dispatches through
// `(subs->handler->*subs->handlerMethod)(...)`. GCC 12's UBSan instrumentation of that expression
// checks (and for the vptr check, loads through) a wrong pointer: a null, misaligned or invalid-vptr
// report on every message, and with recovery on a SEGV at address 0x41 — a compiler defect, not a
// defect of LCM or ours (clang 14 instruments it correctly; a 20-line reproduction without LCM is
// tests/sanitizers/gcc_pmf_member_access.cc, the same report as dotnet/runtime#73927 on gcc 10–12).
// This goes through LCM's plain-function subscription (subscribeFunction) instead, with the method
// a compile-time constant, so the sanitizer builds check every handler and no suppression is needed.
#include <string>

#include <lcm/lcm-cpp.hpp>

namespace insat::service {
namespace internal {
template <auto Method>
struct MemberHandler;

template <class Handler, class Message, void (Handler::*Method)(const lcm::ReceiveBuffer*, const std::string&,
                                                                 const Message*)>
struct MemberHandler<Method> {
  using HandlerType = Handler;
  static void Call(const lcm::ReceiveBuffer* rbuf, const std::string& channel, const Message* message,
                   Handler* handler) {
    (handler->*Method)(rbuf, channel, message);
  }
};

template <class Handler, void (Handler::*Method)(const lcm::ReceiveBuffer*, const std::string&)>
struct MemberHandler<Method> {  // undecoded: the handler decodes (and answers malformed bytes) itself
  using HandlerType = Handler;
  static void Call(const lcm::ReceiveBuffer* rbuf, const std::string& channel, Handler* handler) {
    (handler->*Method)(rbuf, channel);
  }
};
}  // namespace internal

/// Calls `handler->Method(rbuf, channel, message)` for every message decoded on `channel` (or
/// `handler->Method(rbuf, channel)` with the bytes undecoded, per Method's signature); the
/// subscription lives as long as `lcm` (or until lcm.unsubscribe on the returned pointer).
template <auto Method>
lcm::Subscription* Subscribe(lcm::LCM& lcm, const std::string& channel,
                             typename internal::MemberHandler<Method>::HandlerType* handler) {
  return lcm.subscribeFunction(channel, &internal::MemberHandler<Method>::Call, handler);
}

}  // namespace insat::service
