// Text helpers for error messages: a value from the user's input, quoted
// back in a one-line error, cut to a readable length.
#pragma once
#include <cstdio>
#include <string>

namespace teleintent {

// `s` when it has at most `max` bytes, else its first bytes (cut at a UTF-8
// character boundary) + "... (N bytes)": an error line quotes what it got
// without repeating a megabyte-long value.
inline std::string clip_value(const std::string& s, size_t max = 80) {
  if (s.size() <= max) return s;
  size_t n = max;
  while (n > 0 && (static_cast<unsigned char>(s[n]) & 0xC0) == 0x80) --n;  // not inside a multi-byte character
  return s.substr(0, n) + "... (" + std::to_string(s.size()) + " bytes)";
}

// `s` with every byte outside printable ASCII written as \xNN: text taken
// from a binary or damaged input (a YAML error's quoted character, a damaged
// bag's message definition) never reaches the terminal raw.
inline std::string printable(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (const unsigned char c : s) {
    if (c >= 0x20 && c < 0x7f) {
      out += char(c);
    } else {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", c);
      out += hex;
    }
  }
  return out;
}

}  // namespace teleintent
