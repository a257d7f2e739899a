#pragma once
// LCM channel names of the planning service (docs/messages.md). Upper-case defaults; a prefix
// (e.g. "TEST42_") lets tests and several services share one LCM network, and every channel can be
// renamed individually with "KEY=NAME" (KEY: the default name, e.g. INSAT_TASK=MY_TASKS).
#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace insat::service {

/// Default LCM URL: multicast on this host only (ttl=0).
inline constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667?ttl=0";

/// Bytes of UDP receive buffer asked for (WithReceiveBuffer).
inline constexpr int kLcmReceiveBuffer = 4 << 20;

/// `url` with a receive buffer of kLcmReceiveBuffer for a udpm URL that sets none: a Gen3 plan with
/// its feedback law is a plan_t of 0.3–0.5 MB, which LCM sends as 64 kB fragments; the kernel's
/// default buffer (net.core.rmem_default, 208 kB) drops fragments of such a burst, and the plan never
/// arrives. The kernel caps the request at net.core.rmem_max (docs/messages.md, "Large messages").
inline std::string WithReceiveBuffer(const std::string& url) {
  if (url.rfind("udpm://", 0) != 0 || url.find("recv_buf_size=") != std::string::npos) return url;
  return url + (url.find('?') == std::string::npos ? "?" : "&") + "recv_buf_size=" + std::to_string(kLcmReceiveBuffer);
}

struct Channels {
  std::string task = "INSAT_TASK";
  std::string ack = "INSAT_ACK";
  std::string plan = "INSAT_PLAN";
  std::string progress = "INSAT_PROGRESS";
  std::string cancel = "INSAT_CANCEL";
  std::string plan_request = "INSAT_PLAN_REQUEST";
  std::string server_status = "INSAT_SERVER_STATUS";
  std::string robot_command = "ROBOT_COMMAND";
  std::string robot_status = "ROBOT_STATUS";
  std::string robot_execution = "ROBOT_EXECUTION";

  /// Prefix every channel name with `prefix`, then apply "KEY=NAME" overrides (KEY is a default
  /// name). Throws std::invalid_argument on an unknown KEY or a malformed override.
  static Channels Make(const std::string& prefix, const std::vector<std::string>& overrides = {});

  /// (default name, current name) of every channel, in a fixed order.
  std::vector<std::pair<std::string, std::string>> List() const;
};

/// Microseconds since the epoch (utime of every message).
inline std::int64_t NowMicros() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace insat::service
