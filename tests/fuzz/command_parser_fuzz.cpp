// libFuzzer target for the WebSocket command parser (server/src/protocol/command.cpp): any byte
// string must give a Message or a ParseError, never a crash, hang or sanitizer report.
#include "protocol/command.hpp"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const auto result = capstack::server::protocol::parseCommand(text);
  if (const auto* m = std::get_if<capstack::server::protocol::Message>(&result)) {
    // Everything the parser accepted must be safe to hand on: serialisable, finite.
    (void)m->id.dump();
    if (const auto* o = std::get_if<capstack::server::protocol::SetObject>(&m->command))
      for (double v : o->position)
        if (!std::isfinite(v)) __builtin_trap();
    (void)capstack::server::protocol::needsOperator(m->command);
  } else {
    const auto& e = std::get<capstack::server::protocol::ParseError>(result);
    if (e.code.empty() || e.message.empty()) __builtin_trap();
  }
  return 0;
}
