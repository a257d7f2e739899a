#pragma once
// How the project receives LCM messages: DecodeMessage (LCM's generated decode, made safe on hostile
// bytes) and Subscribe<&Handler::Method> (LCM's member-function subscription without its
// pointer-to-member call, decoding through DecodeMessage).
//
// DecodeMessage: LCM 1.3's generated decode throws instead of returning < 0 on some corrupt input —
// a string whose length field is ≤ 0 becomes `assign(p, len - 1)`, std::length_error, and an array
// count < 0 a resize(size_t(count)), std::length_error — and an exception out of an LCM handler
// unwinds through LCM's C dispatch into std::terminate: one corrupt datagram with a valid fingerprint
// killed insat-server (tests/fuzz/fuzz_service_messages.cc found it in 6 executions; the input is in
// tests/fuzz/regressions/service_messages/).
//
// LCM 1.3's `lcm.subscribe(channel, &Handler::Method, handler)` dispatches through
// `(subs->handler->*subs->handlerMethod)(...)`. GCC 12's UBSan instrumentation of that expression
// checks (and for the vptr check, loads through) a wrong pointer: a null, misaligned or invalid-vptr
// report on every message, and with recovery on a SEGV at address 0x41 — a compiler defect, not a
// defect of LCM or ours (clang 14 instruments it correctly; a 20-line reproduction without LCM is
// tests/sanitizers/gcc_pmf_member_access.cc, the same report as dotnet/runtime#73927 on gcc 10–12).
// Subscribe goes through LCM's plain-function subscription (subscribeFunction, undecoded) instead,
// with the method a compile-time constant, so the sanitizer builds check every handler and no
// suppression is needed.
#include <cstddef>
#include <cstdio>
#include <exception>
#include <string>

#include <lcm/lcm-cpp.hpp>

namespace insat::service {

namespace internal {
/// While alive, this thread's ::operator new allocations beyond `bytes` in all throw std::bad_alloc
/// (server/lcm_subscribe.cc replaces the global operator new for it).
class DecodeBudget {
 public:
  explicit DecodeBudget(std::size_t bytes);
  ~DecodeBudget();
  DecodeBudget(const DecodeBudget&) = delete;
  DecodeBudget& operator=(const DecodeBudget&) = delete;

 private:
  std::size_t left_;
  std::size_t* outer_;
};
}  // namespace internal

/// What a decode of `size` bytes may allocate: every array and string the bytes can really hold
/// (a row of an N-dimensional array costs a 24-byte vector per entry of its count), with room.
inline std::size_t DecodeAllocationLimit(int size) { return 64 * static_cast<std::size_t>(size > 0 ? size : 0) + (1u << 20); }

/// Decodes `size` bytes into `message`; false when they are not one such message (LCM's decode
/// returned < 0 or threw). Never throws, and allocates at most DecodeAllocationLimit(size): LCM's
/// generated code resizes an array to its count before it reads the elements, so a count of 2^31 in
/// a 200-byte datagram asked for 14 GB (tests/fuzz/regressions/task_t, bridge_plan).
template <class Message>
bool DecodeMessage(Message& message, const void* data, int size) noexcept {
  try {
    internal::DecodeBudget budget(DecodeAllocationLimit(size));
    return message.decode(data, 0, size) >= 0;
  } catch (const std::exception&) {  // std::length_error, std::bad_alloc from a corrupt length or count
    message = Message();
    return false;
  }
}

namespace internal {
template <auto Method>
struct MemberHandler;

template <class Handler, class Message, void (Handler::*Method)(const lcm::ReceiveBuffer*, const std::string&,
                                                                 const Message*)>
struct MemberHandler<Method> {
  using HandlerType = Handler;
  static void Call(const lcm::ReceiveBuffer* rbuf, const std::string& channel, Handler* handler) {
    Message message;
    if (!DecodeMessage(message, rbuf->data, static_cast<int>(rbuf->data_size))) {
      std::fprintf(stderr, "a message of %u bytes on %s is not a %s: ignored\n", rbuf->data_size, channel.c_str(),
                   Message::getTypeName());
      return;
    }
    (handler->*Method)(rbuf, channel, &message);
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

/// Messages a subscription keeps while its handler is busy (LCM's default is 30, and one beyond
/// them is dropped without a word): insat-server prepares each task on its LCM thread (its scenario
/// loaded, milliseconds each), and of a burst of 80 tasks published at once the 31st and every later
/// one were lost until a client resent them (service_test, "a burst of 80 tasks"). Bounded, so that a
/// flood cannot take the server's memory: LCM keeps the datagrams themselves in its own buffers.
inline constexpr int kSubscriptionQueue = 1000;

/// Calls `handler->Method(rbuf, channel, message)` for every message on `channel` that decodes
/// (DecodeMessage; one that does not is reported on stderr and dropped), or
/// `handler->Method(rbuf, channel)` with the bytes undecoded, per Method's signature); the
/// subscription queues up to kSubscriptionQueue messages and lives as long as `lcm` (or until
/// lcm.unsubscribe on the returned pointer).
template <auto Method>
lcm::Subscription* Subscribe(lcm::LCM& lcm, const std::string& channel,
                             typename internal::MemberHandler<Method>::HandlerType* handler) {
  lcm::Subscription* subscription = lcm.subscribeFunction(channel, &internal::MemberHandler<Method>::Call, handler);
  if (subscription != nullptr) subscription->setQueueCapacity(kSubscriptionQueue);
  return subscription;
}

}  // namespace insat::service
