// The emulated controller's error messages (GetCurErrorInfo, GetErrorDescription):
// the slave-mode errors of docs/rc7m.md's table, in words. Denso's own texts are not
// public; these name the code's meaning and, for the per-joint families, the joint.
#pragma once

#include <cstddef>
#include <cstdint>

namespace densort::emu {

/// `code` in words into out (cap bytes, NUL-terminated), e.g. "J1 software motion limit over".
void error_text(std::uint32_t code, char* out, std::size_t cap) noexcept;

}  // namespace densort::emu
