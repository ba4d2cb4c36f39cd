cmake_minimum_required(VERSION 3.16)
project(manip_dynamics C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(MANIP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(MANIP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# ---- the dynamics core: no FMI, one algorithm per file ---------------------
set(MANIP_CORE_SOURCES
  core/model.c
  core/kinematics.c
  core/rnea.c
  core/crba.c
  core/coriolis_matrices.c
  core/aba.c
  core/fd_cholesky.c
  core/lagrange.c
  core/cartesian.c
  core/energy.c
  core/friction.c
  core/linalg.c)

add_library(manipcore_obj OBJECT ${MANIP_CORE_SOURCES})
target_include_directories(manipcore_obj PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core)
target_compile_definitions(manipcore_obj PRIVATE _GNU_SOURCE)
target_compile_options(manipcore_obj PRIVATE -Wall -Wextra -Wpedantic -Wshadow -O2 -fno-math-errno)

# Shared library for Python (ctypes): harness/core.py loads it.
add_library(manipcore SHARED $<TARGET_OBJECTS:manipcore_obj>)
target_link_libraries(manipcore PRIVATE m)
set_target_properties(manipcore PROPERTIES C_VISIBILITY_PRESET default)

# ---- C tests (ctest) -------------------------------------------------------
enable_testing()
add_executable(test_core tests/test_core.c)
target_link_libraries(test_core PRIVATE manipcore m)
target_include_directories(test_core PRIVATE core)
add_test(NAME core_rr_closed_form COMMAND test_core)

# ---- kernel timing loops (bench/kernels.py loads them) -----------------------
add_library(bench_kernels SHARED ../bench/bench_kernels.c)
target_link_libraries(bench_kernels PRIVATE manipcore m)
target_include_directories(bench_kernels PRIVATE core)
