#include "bcap_errors.hpp"

#include <cstdio>

#include "densort/drives/bcap.hpp"

namespace densort::emu {

void error_text(std::uint32_t code, char* out, std::size_t cap) noexcept {
  // the per-joint families: the code's last digit is the joint, 1..8 (docs/rc7m.md, "Slave-mode errors")
  struct Family {
    std::uint32_t base;
    const char* what;
  };
  static constexpr Family kFamilies[] = {
      {bcap::kESoftLimitBase, "software motion limit over (the command value is beyond the joint's range)"},
      {bcap::kESpeedLimitBase, "command speed limit over"},
      {bcap::kEAccelLimitBase, "command acceleration limit over"},
  };
  for (const Family& f : kFamilies)
    if (code > f.base && code <= f.base + 8) {
      std::snprintf(out, cap, "J%u %s", static_cast<unsigned>(code - f.base), f.what);
      return;
    }
  struct Text {
    std::uint32_t code;
    const char* text;
  };
  static constexpr Text kTexts[] = {
      {bcap::kECmdDelay, "Command value creation delay: the slave-mode buffer ran empty"},
      {bcap::kEBufFull, "Slave-mode buffer full: the command was not taken"},
      {bcap::kSBufFull, "Slave-mode buffer full after this command"},
      {bcap::kENotSlave, "Not in slave mode"},
      {bcap::kEMotorOff, "Motor off (emulator)"},
      {bcap::kENotTakeArm, "The arm is not taken: TakeArm first (emulator)"},
      {bcap::kEArmTaken, "The arm is held by another client (emulator)"},
      {bcap::kENoSlaveTask, "The RobSlave task is not running (emulator)"},
      {bcap::kEClientLost, "The slave-mode client went silent past the watchdog (emulator)"},
      {bcap::kEInvalidArg, "Invalid argument"},
      {bcap::kENotImpl, "Not implemented"},
      {bcap::kEHandle, "Invalid handle"},
      {bcap::kEBusyProc, "Busy: a call of this client still runs"},
  };
  for (const Text& t : kTexts)
    if (t.code == code) {
      std::snprintf(out, cap, "%s", t.text);
      return;
    }
  std::snprintf(out, cap, "Error 0x%08X", static_cast<unsigned>(code));
}

}  // namespace densort::emu
