# Native MuJoCo plugins of pammorph_mj (pammorph.pam, pammorph.spring), built against the
# headers and library of the pinned mujoco wheel (distribution mujoco-core). Driven by
# scikit-build-core from pyproject.toml; standalone:
#   cmake -S native -B build -DMUJOCO_ROOT=<site-packages>/mujoco && cmake --build build
cmake_minimum_required(VERSION 3.15)
project(pammorph_mj_plugins LANGUAGES NONE)

# One clear line when there is no C compiler (instead of CMake's generic failure); kept
# short so that CMake does not wrap it.
include(CheckLanguage)
check_language(C)
if(NOT CMAKE_C_COMPILER)
  message(FATAL_ERROR "pammorph_mj needs a C compiler: apt-get install gcc (or set CC)")
endif()
enable_language(C)

# The mujoco wheel's directory (include/mujoco/*.h, libmujoco.so.<version>).
if(NOT MUJOCO_ROOT)
  find_package(Python COMPONENTS Interpreter REQUIRED)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c
      "import importlib.metadata as m; print(m.distribution('mujoco-core').locate_file('mujoco'))"
    OUTPUT_VARIABLE MUJOCO_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _mj_rc ERROR_QUIET)
  if(NOT _mj_rc EQUAL 0 OR NOT EXISTS "${MUJOCO_ROOT}/include/mujoco/mujoco.h")
    message(FATAL_ERROR "pammorph_mj: mujoco-core not found: set -DMUJOCO_ROOT=<mujoco dir>")
  endif()
endif()
file(GLOB MUJOCO_LIBRARY "${MUJOCO_ROOT}/libmujoco.so.*" "${MUJOCO_ROOT}/libmujoco.*.dylib" "${MUJOCO_ROOT}/mujoco.lib")
list(GET MUJOCO_LIBRARY 0 MUJOCO_LIBRARY)
message(STATUS "pammorph_mj: MuJoCo from ${MUJOCO_ROOT} (${MUJOCO_LIBRARY})")

add_library(pammorph_mj_plugins SHARED
  src/common.c src/pneumatics.c src/pam.c src/spring.c src/skin.c src/skin_qs.c src/skinrom.c src/register.c)
target_include_directories(pammorph_mj_plugins PRIVATE "${MUJOCO_ROOT}/include")
# link by full path: the wheel has no unversioned libmujoco.so; at run time the library is
# found as already loaded by the mujoco module (same soname), the rpath is a fallback
target_link_libraries(pammorph_mj_plugins PRIVATE "${MUJOCO_LIBRARY}" m)
set_target_properties(pammorph_mj_plugins PROPERTIES
  C_STANDARD 11 C_EXTENSIONS ON C_VISIBILITY_PRESET hidden
  BUILD_RPATH "${MUJOCO_ROOT}" INSTALL_RPATH "$ORIGIN/../../mujoco")
# no fused multiply-add, no fast math: the plugin reproduces the Python reference's rounding
target_compile_options(pammorph_mj_plugins PRIVATE -O2 -ffp-contract=off -fno-fast-math -Wall)

if(DEFINED SKBUILD_PLATLIB_DIR OR DEFINED SKBUILD)
  install(TARGETS pammorph_mj_plugins LIBRARY DESTINATION pammorph_mj/_native RUNTIME DESTINATION pammorph_mj/_native)
  # the wheel carries the data folders as package data (pammorph_mj/resources.py); an
  # editable install reads them from the checkout instead
  if(NOT SKBUILD_STATE STREQUAL "editable")
    foreach(folder mjcf skin experiments)
      install(DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/../${folder}/" DESTINATION "pammorph_mj/_data/${folder}")
    endforeach()
  endif()
endif()
