// libFuzzer target: the payload parser and the command-line flag specs, on arbitrary bytes (the text
// of a QR code is untrusted). Properties: nothing throws (except split_list's documented UsageError);
// an accepted payload encodes without error back to the same bytes, and its JSON reads back equal.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string_view>

#include "fuzz_check.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/payload.hpp"

namespace pl = qrl::payload;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const pl::Result<pl::Payload> parsed = pl::parse(text);
  if (parsed) {
    const pl::Result<pl::Encoded> encoded = pl::encode(*parsed.value);
    QRL_FUZZ_CHECK(encoded, "an accepted payload must encode");
    QRL_FUZZ_CHECK(encoded.value->text == text, "encode(parse(text)) must give the text back");
    const pl::Result<pl::Payload> from_json = pl::from_json(pl::to_json(*parsed.value));
    QRL_FUZZ_CHECK(from_json && *from_json.value == *parsed.value, "the JSON form must read back equal");
  } else {
    QRL_FUZZ_CHECK(!parsed.error.message.empty(), "a rejection must say why");
    QRL_FUZZ_CHECK(parsed.error.offset == pl::ParseError::kNoOffset || parsed.error.offset <= size,
                   "the error offset must lie in the text");
    (void)parsed.error.to_string();
  }
  (void)pl::parse_size_spec(text);
  (void)pl::parse_room_spec(text);
  (void)pl::parse_item_spec(text);
  try {
    (void)pl::split_list(text);
  } catch (const qrl::UsageError&) {
  }
  return 0;
}
