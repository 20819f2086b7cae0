cmake_minimum_required(VERSION 3.18)
project(ghc_gym_engine LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)

# nanobind's CMake package, from the nanobind wheel of the build environment.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

# Pinocchio's headers and libraries from the `libpinocchio` wheel, Eigen's from `cmeel-eigen`,
# boost's from `cmeel-boost`: all under a `cmeel.prefix` folder of the build environment.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE cmeel_prefixes ERROR_QUIET)
string(REPLACE ":" ";" cmeel_prefixes "${cmeel_prefixes}")
set(CMEEL_PREFIX "")
foreach(prefix IN LISTS cmeel_prefixes)
  if(NOT CMEEL_PREFIX AND EXISTS "${prefix}/include/pinocchio/multibody.hpp")
    set(CMEEL_PREFIX "${prefix}")
  endif()
endforeach()
if(NOT CMEEL_PREFIX)
  message(FATAL_ERROR "Pinocchio's headers were not found (the libpinocchio wheel); cmeel prefixes: "
                      "'${cmeel_prefixes}'")
endif()
find_library(PINOCCHIO_LIBRARY pinocchio_default PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH REQUIRED)
# eiquadprog (the maintained Goldfarb-Idnani solver), from its wheel: the solver comparison links it.
find_library(EIQUADPROG_LIBRARY eiquadprog PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH REQUIRED)
find_library(BOOST_SERIALIZATION_LIBRARY boost_serialization PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH
             REQUIRED)
message(STATUS "Pinocchio from ${CMEEL_PREFIX}")

# DAQP (MIT; Arnström, Bemporad and Axehill, IEEE TAC 2022), a tick solver: the C sources of its
# source release on PyPI, pinned by hash. An offline build sets FETCHCONTENT_SOURCE_DIR_DAQP to an
# unpacked copy of that release.
include(FetchContent)
if(POLICY CMP0135)  # the unpacked files take the extraction time (CMake >= 3.24)
  cmake_policy(SET CMP0135 NEW)
endif()
FetchContent_Declare(daqp
  URL https://files.pythonhosted.org/packages/c2/5d/6ae925a74c02e68a1356a49261dc42af98fa1cda75c16428e49cb7b1f0f9/daqp-0.11.0.tar.gz
  URL_HASH SHA256=2f27baf18d2acca14186498e651b34e0bed455627e777d3fd8ba655e7e40f920)
FetchContent_MakeAvailable(daqp)  # the release has no top-level CMakeLists.txt: this only unpacks it
file(GLOB DAQP_SOURCES "${daqp_SOURCE_DIR}/csrc/src/*.c")
add_library(daqp_c STATIC ${DAQP_SOURCES})
target_include_directories(daqp_c PUBLIC "${daqp_SOURCE_DIR}/csrc/include")
set_target_properties(daqp_c PROPERTIES POSITION_INDEPENDENT_CODE ON C_VISIBILITY_PRESET hidden)
target_compile_options(daqp_c PRIVATE -O3 -w)

nanobind_add_module(_engine NB_STATIC NOMINSIZE
  cpp/bindings.cpp cpp/ghc_tick.cpp cpp/task_terms.cpp cpp/projectors.cpp cpp/symmetric_eigen.cpp
  cpp/dual_active_set.cpp cpp/daqp_solver.cpp cpp/qp_solvers.cpp cpp/dynamics.cpp cpp/solver_comparison.cpp)
target_include_directories(_engine SYSTEM PRIVATE "${CMEEL_PREFIX}/include" "${CMEEL_PREFIX}/include/eigen3")
# The definitions Pinocchio's CMake package exports (boost's variant needs the larger MPL limits).
target_compile_definitions(_engine PRIVATE
  BOOST_MPL_LIMIT_LIST_SIZE=30 BOOST_MPL_LIMIT_VECTOR_SIZE=30 BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS
  PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION EIGEN_MPL2_ONLY)
target_link_libraries(_engine PRIVATE daqp_c "${PINOCCHIO_LIBRARY}" "${BOOST_SERIALIZATION_LIBRARY}" "${EIQUADPROG_LIBRARY}")
# At run time the libraries come from the installed `pin` wheel: ghc_gym imports pinocchio
# before this module (the loader then reuses the loaded libraries); the relative run path finds
# them in a plain site-packages install too.
set_target_properties(_engine PROPERTIES
  INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib" BUILD_WITH_INSTALL_RPATH ON)
install(TARGETS _engine LIBRARY DESTINATION ghc_gym/controller)
