# densort's version has one source: `version` in pyproject.toml's [project] table.
# This reads it for project(VERSION) before project() runs (so no project variables here),
# and checks it against the version scikit-build-core passes, when it builds the wheel.
file(STRINGS "${CMAKE_CURRENT_LIST_DIR}/../pyproject.toml" _densort_version_line
     REGEX "^version[ \t]*=[ \t]*\"[^\"]*\"" LIMIT_COUNT 1)
if(NOT _densort_version_line MATCHES "\"([0-9]+\\.[0-9]+\\.[0-9]+)([^\"]*)\"")
  message(FATAL_ERROR "pyproject.toml: no version = \"MAJOR.MINOR.PATCH\" line in [project]")
endif()
set(DENSORT_VERSION "${CMAKE_MATCH_1}")               # numeric, for project(VERSION)
set(DENSORT_VERSION_STRING "${CMAKE_MATCH_1}${CMAKE_MATCH_2}")  # as written, e.g. 0.2.0rc1
if(DEFINED SKBUILD_PROJECT_VERSION_FULL AND NOT SKBUILD_PROJECT_VERSION_FULL STREQUAL DENSORT_VERSION_STRING)
  message(FATAL_ERROR "version: pyproject.toml says ${DENSORT_VERSION_STRING}, "
                      "scikit-build-core ${SKBUILD_PROJECT_VERSION_FULL}")
endif()
unset(_densort_version_line)
