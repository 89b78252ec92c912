// QR encoding with libqrencode: byte mode, error correction M, smallest version <= kMaxQrVersion.
#include <qrencode.h>

#include <cerrno>
#include <cstring>
#include <memory>
#include <string>

#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::marker {
namespace {

// Byte-mode capacity at error correction M (ISO/IEC 18004 table 7), versions 1..10.
constexpr int kByteCapacityM[kMaxQrVersion + 1] = {0, 14, 26, 42, 62, 84, 106, 122, 152, 180, 213};

struct QrcodeDeleter {
  void operator()(QRcode* code) const { QRcode_free(code); }
};

}  // namespace

QrSymbol encode_qr(std::string_view text) {
  const int capacity = kByteCapacityM[kMaxQrVersion];
  if (text.empty()) throw Error("payload is empty: a QR landmark needs at least 1 byte");
  if (text.size() > static_cast<std::size_t>(capacity)) {
    throw Error("payload of " + std::to_string(text.size()) + " bytes exceeds the standard's capacity of " +
                std::to_string(capacity) + " bytes (QR version " + std::to_string(kMaxQrVersion) +
                ", error correction M, byte mode)");
  }
  // QRcode_encodeData: byte mode for the whole text (NUL bytes allowed); version 0 = smallest that fits.
  errno = 0;
  std::unique_ptr<QRcode, QrcodeDeleter> code(QRcode_encodeData(
      static_cast<int>(text.size()), reinterpret_cast<const unsigned char*>(text.data()), 0, QR_ECLEVEL_M));
  if (!code) {
    throw Error("libqrencode failed to encode a payload of " + std::to_string(text.size()) +
                " bytes: " + (errno ? std::strerror(errno) : "unknown error"));
  }
  if (code->version > kMaxQrVersion) {  // cannot happen within the capacity above; keep the promise anyway
    throw Error("payload of " + std::to_string(text.size()) + " bytes needs QR version " +
                std::to_string(code->version) + ", above the standard's maximum " +
                std::to_string(kMaxQrVersion));
  }
  QrSymbol symbol;
  symbol.version = code->version;
  symbol.size = code->width;
  const std::size_t n = static_cast<std::size_t>(code->width) * static_cast<std::size_t>(code->width);
  symbol.dark.resize(n);
  // libqrencode: bit 0 of each byte is the module colour (1 = dark), rows from the top.
  for (std::size_t i = 0; i < n; ++i) symbol.dark[i] = code->data[i] & 1u;
  return symbol;
}

}  // namespace qrl::marker
