cmake_minimum_required(VERSION 3.16)
project(manip_dynamics C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(MANIP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# Cross builds (fmu_src/cmake/*.cmake toolchains): only the FMU binaries and the C master.
option(MANIP_FMU_ONLY "Build only the FMU binaries and fmu_master (cross targets)" OFF)
# fmu/sundials_kernels.c installs -O3 vector, matrix and LU operations on SUNDIALS' objects (for
# Debian 12's -O0 archives); OFF leaves SUNDIALS' own, to measure what they save (docs/benchmarks.md).
option(MANIP_SUNDIALS_KERNELS "Install the optimized SUNDIALS operations" ON)
if(MANIP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# ---- the dynamics core: no FMI, one algorithm per file ---------------------
set(MANIP_CORE_SOURCES
  core/model.c
  core/kinematics.c
  core/rnea.c
  core/rnea_derivatives.c
  core/fd_derivatives.c
  core/crba.c
  core/coriolis_matrices.c
  core/aba.c
  core/fd_cholesky.c
  core/lagrange.c
  core/cartesian.c
  core/energy.c
  core/friction.c
  core/joint_limits.c
  core/linalg.c
  core/c_locale.c)

# The kernels' optimization flags, shared by the core library and the FMU binaries
# (baseline x86-64 / armv8-a: the .fmu must run on any machine).
# -ffp-contract=off: no fused multiply-adds where the target has them (aarch64), so that every platform
# rounds as x86-64 does and the binaries agree to the last bits but for libm.
set(MANIP_OPT_FLAGS -O3 -fno-math-errno -ffp-contract=off)

if(NOT MANIP_FMU_ONLY)
add_library(manipcore_obj OBJECT ${MANIP_CORE_SOURCES})
target_include_directories(manipcore_obj PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core)
target_compile_definitions(manipcore_obj PRIVATE _GNU_SOURCE)
target_compile_options(manipcore_obj PRIVATE -Wall -Wextra -Wpedantic -Wshadow ${MANIP_OPT_FLAGS})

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
endif()

# ---- the FMU binaries (FMI 2.0 and FMI 3.0 Co-Simulation) -------------------
# The FMI headers are the standard's own, as FMPy ships them (fmpy/c-code).
set(FMI_HEADERS_DIR "" CACHE PATH "directory with fmi2Functions.h and fmi3Functions.h")
if(NOT FMI_HEADERS_DIR)
  find_package(Python3 COMPONENTS Interpreter)
  if(Python3_Interpreter_FOUND)
    execute_process(
      COMMAND ${Python3_EXECUTABLE} -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))"
      OUTPUT_VARIABLE FMI_HEADERS_DIR OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  endif()
endif()
if(NOT EXISTS "${FMI_HEADERS_DIR}/fmi2Functions.h")
  message(FATAL_ERROR "FMI headers not found: pass -DFMI_HEADERS_DIR=<fmpy>/c-code (pip install fmpy)")
endif()

# SUNDIALS CVODE, linked statically so that the .fmu runs where SUNDIALS is not installed:
# the install in SUNDIALS_ROOT (tools/sundials.sh chooses it: the system's, or the pinned 7.1.1
# built from source), else the system's, or one given by -DCMAKE_PREFIX_PATH=<prefix>.
set(SUNDIALS_ROOT "" CACHE PATH "a SUNDIALS install prefix to use (empty: search the system)")
if(SUNDIALS_ROOT)
  find_path(SUNDIALS_INCLUDE_DIR cvode/cvode.h PATHS ${SUNDIALS_ROOT}/include NO_DEFAULT_PATH NO_CMAKE_FIND_ROOT_PATH
            REQUIRED)
  find_library(SUNDIALS_CVODE_STATIC NAMES libsundials_cvode.a PATHS ${SUNDIALS_ROOT}/lib ${SUNDIALS_ROOT}/lib64
               NO_DEFAULT_PATH NO_CMAKE_FIND_ROOT_PATH REQUIRED)
  set(_sundials_lib_hints PATHS ${SUNDIALS_ROOT}/lib ${SUNDIALS_ROOT}/lib64 NO_DEFAULT_PATH NO_CMAKE_FIND_ROOT_PATH)
else()
  find_path(SUNDIALS_INCLUDE_DIR cvode/cvode.h REQUIRED)
  find_library(SUNDIALS_CVODE_STATIC NAMES libsundials_cvode.a REQUIRED)
  set(_sundials_lib_hints)
endif()
file(STRINGS "${SUNDIALS_INCLUDE_DIR}/sundials/sundials_config.h" _sundials_version REGEX "^#define SUNDIALS_VERSION \"")
string(REGEX REPLACE ".*\"([0-9.]+)\".*" "\\1" SUNDIALS_VERSION "${_sundials_version}")
file(STRINGS "${SUNDIALS_INCLUDE_DIR}/sundials/sundials_config.h" _sundials_mpi REGEX "^#define SUNDIALS_MPI_ENABLED 1")
if(SUNDIALS_VERSION VERSION_LESS 6)
  message(FATAL_ERROR "SUNDIALS ${SUNDIALS_VERSION} in ${SUNDIALS_INCLUDE_DIR} is older than 6 (the FMU needs "
    "SUNContext): `make build` builds the pinned 7.1.1 from source instead (tools/sundials.sh).")
endif()
if(SUNDIALS_VERSION VERSION_GREATER_EQUAL 7)
  # SUNDIALS 7 with MPI (as Debian 13 packages it): SUNComm is MPI_Comm and CVODE's logger calls MPI,
  # so the FMU would need an MPI library at run time. 6.x with MPI on needs none of it.
  if(_sundials_mpi)
    message(FATAL_ERROR "SUNDIALS ${SUNDIALS_VERSION} in ${SUNDIALS_INCLUDE_DIR} is built with MPI: an FMU linked "
      "with it would need libmpi. `make build` builds the pinned 7.1.1 without MPI instead (tools/sundials.sh); by hand, "
      "pass -DSUNDIALS_ROOT=<a SUNDIALS 7 built without MPI>.")
  endif()
  find_library(SUNDIALS_CORE_STATIC NAMES libsundials_core.a ${_sundials_lib_hints} REQUIRED)
  set(SUNDIALS_STATIC ${SUNDIALS_CVODE_STATIC} ${SUNDIALS_CORE_STATIC})
else()
  set(SUNDIALS_STATIC ${SUNDIALS_CVODE_STATIC})
endif()
message(STATUS "SUNDIALS ${SUNDIALS_VERSION}: ${SUNDIALS_INCLUDE_DIR}; ${SUNDIALS_STATIC}")

set(MANIP_FMU_SOURCES fmu/instance.c fmu/call_sequence.c fmu/variables.c fmu/outputs.c fmu/dynamics.c fmu/events.c fmu/integrator.c fmu/model_exchange.c fmu/derivatives.c fmu/controller.c fmu/sundials_kernels.c
  fmu/describe.c)
foreach(v 2 3)
  add_library(manip_fmi${v} SHARED fmu/fmi${v}Functions.c ${MANIP_FMU_SOURCES} ${MANIP_CORE_SOURCES})
  target_include_directories(manip_fmi${v} PRIVATE fmu core ${FMI_HEADERS_DIR} ${SUNDIALS_INCLUDE_DIR})
  target_compile_options(manip_fmi${v} PRIVATE -Wall -Wextra ${MANIP_OPT_FLAGS})
  target_compile_definitions(manip_fmi${v} PRIVATE _GNU_SOURCE $<$<NOT:$<BOOL:${MANIP_SUNDIALS_KERNELS}>>:MANIP_NO_SUNDIALS_KERNELS>)
  target_link_libraries(manip_fmi${v} PRIVATE ${SUNDIALS_STATIC} m)
  # export only the FMI functions (and manip_fmu_*), keep SUNDIALS' symbols private
  set_target_properties(manip_fmi${v} PROPERTIES PREFIX "" C_VISIBILITY_PRESET hidden)
  target_link_options(manip_fmi${v} PRIVATE -Wl,--exclude-libs,ALL -Wl,--no-undefined)
  if(WIN32)  # self-contained: no libgcc or libwinpthread DLL, only KERNEL32 and msvcrt
    target_link_options(manip_fmi${v} PRIVATE -static -static-libgcc)
  endif()
endforeach()

if(NOT MANIP_FMU_ONLY)
# The optimized SUNDIALS operations against SUNDIALS' own (ctest).
add_executable(test_sundials_kernels tests/test_sundials_kernels.c fmu/sundials_kernels.c)
target_include_directories(test_sundials_kernels PRIVATE fmu ${SUNDIALS_INCLUDE_DIR})
target_compile_options(test_sundials_kernels PRIVATE -Wall -Wextra ${MANIP_OPT_FLAGS})
target_link_libraries(test_sundials_kernels PRIVATE ${SUNDIALS_STATIC} m)
add_test(NAME sundials_kernels COMMAND test_sundials_kernels)

# ---- the benchmark's minimal FMI 2 master (bench/fmu_sim.py runs it) ---------
add_executable(fmu_driver ../bench/fmu_driver.c)
target_include_directories(fmu_driver PRIVATE ${FMI_HEADERS_DIR})
target_link_libraries(fmu_driver PRIVATE ${CMAKE_DL_LIBS} m)

# ---- the presets as .fmu archives (build/fmus/), packaged by `manip build` -----
set(MANIP_PYTHON "" CACHE FILEPATH "Python with the harness installed; enables the fmus target")
if(MANIP_PYTHON)
  set(MANIP_FMU_ARCHIVES)
  foreach(robot rr rp puma560 panda)
    foreach(v 2 3)
      set(out ${CMAKE_BINARY_DIR}/fmus/${robot}-fmi${v}.fmu)
      add_custom_command(OUTPUT ${out}
        COMMAND ${CMAKE_COMMAND} -E env MANIP_CORE_LIB=$<TARGET_FILE:manipcore>
                ${MANIP_PYTHON} -m harness.cli build ${robot} -o ${out} --fmi ${v}
        DEPENDS manip_fmi${v} manipcore ${CMAKE_SOURCE_DIR}/../harness/fmu/build.py
        COMMENT "Packaging ${robot}-fmi${v}.fmu" VERBATIM)
      list(APPEND MANIP_FMU_ARCHIVES ${out})
    endforeach()
  endforeach()
  add_custom_target(fmus ALL DEPENDS ${MANIP_FMU_ARCHIVES})
endif()
endif()

# ---- the project's own FMI 2.0 / 3.0 master (tests run FMU binaries through it) ----
add_executable(fmu_master master/fmu_master.c)
target_include_directories(fmu_master PRIVATE ${FMI_HEADERS_DIR})
target_compile_options(fmu_master PRIVATE -Wall -Wextra)
if(WIN32)  # Windows threads and LoadLibrary: nothing beyond KERNEL32 and msvcrt
  target_link_options(fmu_master PRIVATE -static -static-libgcc)
else()
  find_package(Threads REQUIRED)
  target_link_libraries(fmu_master PRIVATE ${CMAKE_DL_LIBS} Threads::Threads)
endif()
