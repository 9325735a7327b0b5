# A C++ program outside densort's tree, built against the installed densort package:
#   cmake --install BUILD --prefix PREFIX         (densort's build; --component devel from tools/setup's build/py)
#   cmake -S examples/cpp_downstream -B OUT -DCMAKE_PREFIX_PATH=PREFIX && cmake --build OUT && OUT/downstream
# tests/python/test_cmake_package.py builds and runs it.
cmake_minimum_required(VERSION 3.20)
project(densort_downstream LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(densort 0.1 REQUIRED)
add_executable(downstream main.cpp)
target_link_libraries(downstream PRIVATE densort::engine)  # densort::core comes with it
target_compile_definitions(downstream PRIVATE DENSORT_DATA_DIR="${densort_DATA_DIR}")
