// libFuzzer target: bytes on INSAT_CANCEL and INSAT_PLAN_REQUEST (the first byte picks the channel),
// decoded as the server decodes them (DecodeMessage, server/lcm_subscribe.h; a failure is answered
// as a bad message), then the fields the server reads. scripts/fuzz service_messages SECONDS.
#include <cstddef>
#include <cstdint>
#include <string>

#include "insat/cancel_t.hpp"
#include "insat/plan_request_t.hpp"
#include "server/lcm_subscribe.h"

namespace {
template <class Message>
void DecodeAs(const std::uint8_t* data, std::size_t size) {
  Message m;
  if (!insat::service::DecodeMessage(m, data, static_cast<int>(size))) return;
  volatile std::size_t n = m.task_id.size();  // the key the server looks up
  (void)n;
  // (No encode round trip: LCM keeps a string's bytes up to its length field, NULs included, and
  // encodes up to the first NUL, so a decoded id with a NUL encodes shorter — harmless here: the
  // server looks the id up, and a task_id with control characters is refused.)
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  if (data[0] & 1) {
    DecodeAs<insat::plan_request_t>(data + 1, size - 1);
  } else {
    DecodeAs<insat::cancel_t>(data + 1, size - 1);
  }
  return 0;
}
