cmake_minimum_required(VERSION 3.18)
project(hfao LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.9 COMPONENTS Interpreter Development.Module REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

# The compute core: the one sweep (src/core, header-only) and its CPU backend,
# plus the brute-force oracle. Knows nothing of Python.
add_library(hfao_core STATIC
  src/cpu/compute_cpu.cpp src/cpu/compute_cpu_avx512.cpp src/cpu/compute_cpu_avx2.cpp
  src/reference/brute_force.cpp)
target_include_directories(hfao_core PUBLIC include)
target_link_libraries(hfao_core PUBLIC OpenMP::OpenMP_CXX)
set_target_properties(hfao_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  # No contraction into FMA: the scalar and SIMD paths then agree to the last bit.
  target_compile_options(hfao_core PRIVATE -O3 -Wall -Wextra -fno-math-errno -ffp-contract=off)
endif()

# The SIMD lanes: one translation unit compiled for each, chosen at run time.
option(HFAO_SIMD "Build the AVX2 and AVX-512 CPU lanes (x86-64)" ON)
if(HFAO_SIMD AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64"
   AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_definitions(hfao_core PRIVATE HFAO_HAVE_AVX512=1 HFAO_HAVE_AVX2=1)
  set_source_files_properties(src/cpu/compute_cpu_avx512.cpp PROPERTIES
    COMPILE_OPTIONS "-mavx512f;-mavx512dq;-mavx512bw;-mavx512vl")
  set_source_files_properties(src/cpu/compute_cpu_avx2.cpp PROPERTIES
    COMPILE_OPTIONS "-mavx2")
else()
  target_compile_definitions(hfao_core PRIVATE HFAO_HAVE_AVX512=0 HFAO_HAVE_AVX2=0)
endif()

# The CUDA backend, when a CUDA toolkit is found (the same sweep, from src/core);
# otherwise a stub that reports it absent.
option(HFAO_CUDA "Build the CUDA backend if a CUDA toolkit is found" ON)
if(HFAO_CUDA)
  include(CheckLanguage)
  check_language(CUDA)
endif()
if(HFAO_CUDA AND CMAKE_CUDA_COMPILER)
  if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
    # Hopper machine code, plus PTX that any newer GPU (Turing on) compiles at load.
    set(CMAKE_CUDA_ARCHITECTURES "90-real;75-virtual")
  endif()
  enable_language(CUDA)
  find_package(CUDAToolkit REQUIRED)
  add_library(hfao_cuda STATIC src/cuda/compute_cuda.cu src/cuda/gl_interop.cu)
  set_target_properties(hfao_cuda PROPERTIES CUDA_STANDARD 17 POSITION_INDEPENDENT_CODE ON)
  # No FMA contraction (closer to the CPU's results); approximate division and square
  # root (2 ulp; the CUDA = CPU test holds at 1e-5).
  target_compile_options(hfao_cuda PRIVATE
    $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr -O3 --fmad=false -prec-div=false -prec-sqrt=false -lineinfo>)
  target_link_libraries(hfao_cuda PUBLIC CUDA::cudart_static)
  # 32-bit texel arithmetic in the kernels (the core's Index; fields under 2^31 cells).
  target_compile_definitions(hfao_cuda PRIVATE HFAO_INDEX_BITS=32)
  set(HFAO_HAVE_CUDA 1)
else()
  add_library(hfao_cuda STATIC src/cuda/compute_cuda_stub.cpp)
  set_target_properties(hfao_cuda PROPERTIES POSITION_INDEPENDENT_CODE ON)
  set(HFAO_HAVE_CUDA 0)
endif()
target_include_directories(hfao_cuda PUBLIC include)
message(STATUS "hfao: CUDA backend ${HFAO_HAVE_CUDA}")

nanobind_add_module(_core STABLE_ABI NB_STATIC src/bindings/module.cpp)
target_link_libraries(_core PRIVATE hfao_core hfao_cuda)
target_compile_definitions(_core PRIVATE HFAO_HAVE_CUDA=${HFAO_HAVE_CUDA})
install(TARGETS _core LIBRARY DESTINATION hfao)
