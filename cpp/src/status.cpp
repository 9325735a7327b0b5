#include "densort/status.hpp"

#include "densort/control_cycle.hpp"
#include "densort/drive.hpp"

namespace densort {

#define DENSORT_STATUS_FILL_S(name, type, source) out.name = static_cast<DENSORT_STATUS_CTYPE(type)>(source);
#define DENSORT_STATUS_FILL_J(name, type, source) \
  for (int i = 0; i < kMaxJoints; ++i)            \
    out.name[i] = i < s.n ? static_cast<DENSORT_STATUS_CTYPE(type)>(source) : DENSORT_STATUS_CTYPE(type){};
#define DENSORT_STATUS_FILL(name, type, shape, source, doc) DENSORT_STATUS_FILL_##shape(name, type, source)

void fill_status(const StatusSources& s, StatusSample& out) noexcept {
  DENSORT_STATUS_FIELDS(DENSORT_STATUS_FILL, DENSORT_STATUS_FILL, DENSORT_STATUS_NONE, DENSORT_STATUS_NONE)
}

void fill_wire(const WireSources& w, StatusWire& out) noexcept {
  DENSORT_STATUS_FIELDS(DENSORT_STATUS_NONE, DENSORT_STATUS_NONE, DENSORT_STATUS_FILL, DENSORT_STATUS_NONE)
}

const std::vector<StatusFieldInfo>& status_fields() {
#define DENSORT_STATUS_ROW(origin, name, type, shape, doc) \
  StatusFieldInfo{#name, #type, DENSORT_STATUS_COUNT(shape), #shape[0] == 'J', origin, doc},
#define DENSORT_STATUS_ROW_CYCLE(name, type, shape, source, doc) DENSORT_STATUS_ROW("cycle", name, type, shape, doc)
#define DENSORT_STATUS_ROW_LOCAL(name, type, shape, source, doc) DENSORT_STATUS_ROW("local", name, type, shape, doc)
#define DENSORT_STATUS_ROW_WIRE(name, type, shape, source, doc) DENSORT_STATUS_ROW("wire", name, type, shape, doc)
#define DENSORT_STATUS_ROW_SEAL(name, type, shape, source, doc) DENSORT_STATUS_ROW("seal", name, type, shape, doc)
  static const std::vector<StatusFieldInfo> fields{DENSORT_STATUS_FIELDS(
      DENSORT_STATUS_ROW_CYCLE, DENSORT_STATUS_ROW_LOCAL, DENSORT_STATUS_ROW_WIRE, DENSORT_STATUS_ROW_SEAL)};
  return fields;
}

}  // namespace densort
