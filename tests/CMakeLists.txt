find_package(doctest REQUIRED)
# The tests compare JsonValue with nlohmann-json and read configs with the optional io/json_config.hpp.
find_package(nlohmann_json 3 REQUIRED)

# One runner; each file tests one header and is named after it (tests/<folder>/test_<header>.cpp).
add_executable(simbelief_tests
  main.cpp
  support/test_allocation_counter.cpp
  core/test_concepts.cpp
  core/test_random.cpp
  core/test_math.cpp
  core/test_serialization.cpp
  core/test_error.cpp
  core/test_checkpoint.cpp
  io/test_json_value.cpp
  io/test_config_describe.cpp
  detail/test_box_muller.cpp
  detail/test_exact_sqrt.cpp
  detail/test_gemm.cpp
  detail/test_dense.cpp
  detail/test_lanes.cpp
  nn/test_mlp.cpp
  nn/test_gru.cpp
  nn/test_norm.cpp
  nn/test_batch_norm_mlp.cpp
  nn/test_snail_blocks.cpp
  belief/test_context_encoder.cpp
  belief/test_vae.cpp
  belief/test_bisimulation.cpp
  belief/test_gaussian_mixture_belief.cpp
  belief/test_bisim_belief_learner.cpp
  belief/test_hyperx_learner.cpp
  belief/test_permutation_invariant_encoder.cpp
  belief/test_causal_belief_encoders.cpp
  model/test_latent_dynamics.cpp
  training/test_meta_trainer.cpp
  training/test_pearl_trainer.cpp
  training/test_rl2_trainer.cpp
  training/test_metacure_trainer.cpp
  optim/test_adam.cpp
  optim/test_block_adam.cpp
  distributions/test_distributions.cpp
  rl/test_sac.cpp
  rl/test_recurrent_sac.cpp
  rl/test_task_replay.cpp
  env/test_point_robot.cpp
  env/test_bamdp_wrapper.cpp
  env/test_panda.cpp
  exploration/test_exploration.cpp)
target_include_directories(simbelief_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(simbelief_tests PRIVATE simbelief::simbelief doctest::doctest nlohmann_json::nlohmann_json)
simbelief_target_options(simbelief_tests)

# Unit tests (everything but the learning and slow suites) and the seeded learning smoke tests.
# The test preset excludes the label "slow", reserved for long learning runs.
add_test(NAME unit COMMAND simbelief_tests --test-suite-exclude=learning,slow)
add_test(NAME learning COMMAND simbelief_tests --test-suite=learning)
set_tests_properties(learning PROPERTIES LABELS learning TIMEOUT 600)

# Policy export: a generator writes headers from seeded trainers at build time; the test compiles
# them (standard library only) beside the library and compares actions bitwise.
add_executable(simbelief_export_generator export/generate_policies.cpp)
target_link_libraries(simbelief_export_generator PRIVATE simbelief::simbelief)
simbelief_target_options(simbelief_export_generator)
set(export_dir ${CMAKE_CURRENT_BINARY_DIR}/export_generated)
set(export_headers ${export_dir}/policy_reference_encoder.hpp ${export_dir}/policy_offset_inside.hpp
    ${export_dir}/policy_offset_outside_latent_off.hpp)
add_custom_command(OUTPUT ${export_headers}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${export_dir}
  COMMAND simbelief_export_generator ${export_dir}
  DEPENDS simbelief_export_generator
  COMMENT "Exporting the test policies")
add_executable(simbelief_export_tests main.cpp export/test_policy_export.cpp ${export_headers})
target_include_directories(simbelief_export_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${export_dir})
target_link_libraries(simbelief_export_tests PRIVATE simbelief::simbelief doctest::doctest)
simbelief_target_options(simbelief_export_tests)
add_test(NAME policy_export COMMAND simbelief_export_tests)

# Self-containment: every public header compiles alone (one generated TU per header).
file(GLOB_RECURSE SIMBELIEF_PUBLIC_HEADERS RELATIVE ${PROJECT_SOURCE_DIR}/include
     ${PROJECT_SOURCE_DIR}/include/simbelief/*.hpp)
set(compile_sources "")
foreach(header IN LISTS SIMBELIEF_PUBLIC_HEADERS)
  if(header MATCHES "/detail/" OR header MATCHES "/adapters/")
    continue()
  endif()
  string(REPLACE "/" "_" stem ${header})
  string(REPLACE ".hpp" ".cpp" stem ${stem})
  set(tu ${CMAKE_CURRENT_BINARY_DIR}/compile/${stem})
  file(WRITE ${tu}.tmp "#include <${header}>\n#include <${header}>\n")
  configure_file(${tu}.tmp ${tu} COPYONLY)
  list(APPEND compile_sources ${tu})
endforeach()
add_library(simbelief_header_compile OBJECT ${compile_sources})
target_link_libraries(simbelief_header_compile PRIVATE simbelief::simbelief nlohmann_json::nlohmann_json)
simbelief_target_options(simbelief_header_compile)

# Whole-program checks of the example: exact resume after SIGKILL, refusal of corrupt checkpoints.
if(SIMBELIEF_BUILD_EXAMPLES)
  add_test(NAME resume_after_kill COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/resume_after_kill.sh
           $<TARGET_FILE:point_robot_sparse>)
  set_tests_properties(resume_after_kill PROPERTIES LABELS learning TIMEOUT 600)
  # The README's user program (a MetaRun in ~20 lines): exact resume after SIGKILL, and the
  # README's copy of the program is the file that is built.
  add_test(NAME user_program_resume COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/user_program_resume.sh
           $<TARGET_FILE:user_program> $<TARGET_FILE:point_robot_sparse> ${PROJECT_SOURCE_DIR})
  set_tests_properties(user_program_resume PROPERTIES LABELS learning TIMEOUT 600)
  # A MetaTrainer over a Module, environment and task family written in the example: trained eval
  # success must beat the untrained policy's, both measured in the run.
  add_test(NAME custom_components COMMAND $<TARGET_FILE:custom_components> --check)
  set_tests_properties(custom_components PROPERTIES LABELS learning TIMEOUT 600)
  # JSON configs (replay, overrides, rejected keys and values) and evaluation-only runs.
  add_test(NAME config_and_eval_only COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/config_and_eval_only.sh
           $<TARGET_FILE:point_robot_sparse>)
  set_tests_properties(config_and_eval_only PROPERTIES TIMEOUT 600)
  # The VariBAD baseline through the example: matched = the latent-off bits, labels, native preset,
  # refused values, resume after kill -9.
  add_test(NAME varibad COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/varibad.sh $<TARGET_FILE:point_robot_sparse>)
  set_tests_properties(varibad PROPERTIES TIMEOUT 600)
  add_test(NAME hyperx COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/hyperx.sh $<TARGET_FILE:point_robot_sparse>)
  set_tests_properties(hyperx PROPERTIES TIMEOUT 600)
  add_test(NAME pearl COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/pearl.sh $<TARGET_FILE:point_robot_sparse>)
  set_tests_properties(pearl PROPERTIES TIMEOUT 600)
  add_test(NAME rl2 COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/rl2.sh $<TARGET_FILE:point_robot_sparse>)
  set_tests_properties(rl2 PROPERTIES TIMEOUT 600)
  add_test(NAME metacure COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/metacure.sh $<TARGET_FILE:point_robot_sparse>)
  set_tests_properties(metacure PROPERTIES TIMEOUT 600)
  # tools/: every plot rendered from a tiny training with dumps, and a tiny multi-seed sweep.
  add_test(NAME plots COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/plots.sh $<TARGET_FILE:point_robot_sparse>)
  add_test(NAME sweep COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/sweep.sh $<TARGET_FILE:point_robot_sparse>)
  set_tests_properties(plots sweep PROPERTIES TIMEOUT 600)
  # No CPU-dependent estimate instructions (rsqrt14, rcp14, ...) in the compiled library code.
  add_test(NAME no_estimate_instructions COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/no_estimate_instructions.sh
           $<TARGET_FILE:point_robot_sparse> $<TARGET_FILE:sac_point_robot> $<TARGET_FILE:panda_reach>)
  set_tests_properties(no_estimate_instructions PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
  # Label "slow" (skipped by the test preset and CI): the fast preset's full runs of seeds 1-3 must
  # reach the acceptance of docs/results.md (mean final eval success >= 0.9, each run <= 20 min).
  add_test(NAME fast_preset COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/fast_preset.sh $<TARGET_FILE:point_robot_sparse>)
  set_tests_properties(fast_preset PROPERTIES LABELS slow TIMEOUT 3600)
endif()

# MuJoCo task suites (only with -DSIMBELIEF_WITH_MUJOCO=ON): their own runner, ctest label "mujoco",
# and a self-compile of every adapter header (the loop above skips /adapters/).
if(SIMBELIEF_WITH_MUJOCO)
  file(GLOB SIMBELIEF_MUJOCO_HEADERS RELATIVE ${PROJECT_SOURCE_DIR}/include
       ${PROJECT_SOURCE_DIR}/include/simbelief/adapters/mujoco/*.hpp)
  set(mujoco_compile_sources "")
  foreach(header IN LISTS SIMBELIEF_MUJOCO_HEADERS)
    string(REPLACE "/" "_" stem ${header})
    string(REPLACE ".hpp" ".cpp" stem ${stem})
    set(tu ${CMAKE_CURRENT_BINARY_DIR}/compile/${stem})
    file(WRITE ${tu}.tmp "#include <${header}>\n#include <${header}>\n")
    configure_file(${tu}.tmp ${tu} COPYONLY)
    list(APPEND mujoco_compile_sources ${tu})
  endforeach()
  add_library(simbelief_mujoco_header_compile OBJECT ${mujoco_compile_sources})
  target_link_libraries(simbelief_mujoco_header_compile PRIVATE simbelief::mujoco)
  simbelief_target_options(simbelief_mujoco_header_compile)

  add_executable(simbelief_mujoco_tests
    main.cpp
    adapters/mujoco/test_cheetah_vel_sparse.cpp
    adapters/mujoco/test_walker_rand_params.cpp
    adapters/mujoco/test_mujoco_trainer.cpp
    adapters/mujoco/test_mujoco_panda.cpp)
  target_include_directories(simbelief_mujoco_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(simbelief_mujoco_tests PRIVATE simbelief::mujoco doctest::doctest)
  simbelief_target_options(simbelief_mujoco_tests)
  add_dependencies(simbelief_mujoco_tests simbelief_mujoco_header_compile)
  add_test(NAME mujoco COMMAND simbelief_mujoco_tests)
  set_tests_properties(mujoco PROPERTIES LABELS mujoco TIMEOUT 300)
endif()

# Bullet Panda backends and tasks (only with -DSIMBELIEF_WITH_BULLET=ON): their own runner, ctest label
# "bullet", and a self-compile of every adapter header (the loop above skips /adapters/).
if(SIMBELIEF_WITH_BULLET)
  file(GLOB SIMBELIEF_BULLET_HEADERS RELATIVE ${PROJECT_SOURCE_DIR}/include
       ${PROJECT_SOURCE_DIR}/include/simbelief/adapters/bullet/*.hpp)
  set(bullet_compile_sources "")
  foreach(header IN LISTS SIMBELIEF_BULLET_HEADERS)
    string(REPLACE "/" "_" stem ${header})
    string(REPLACE ".hpp" ".cpp" stem ${stem})
    set(tu ${CMAKE_CURRENT_BINARY_DIR}/compile/${stem})
    file(WRITE ${tu}.tmp "#include <${header}>\n#include <${header}>\n")
    configure_file(${tu}.tmp ${tu} COPYONLY)
    list(APPEND bullet_compile_sources ${tu})
  endforeach()
  add_library(simbelief_bullet_header_compile OBJECT ${bullet_compile_sources})
  target_link_libraries(simbelief_bullet_header_compile PRIVATE simbelief::bullet)
  simbelief_target_options(simbelief_bullet_header_compile)

  add_executable(simbelief_bullet_tests main.cpp adapters/bullet/test_bullet_panda.cpp)
  target_include_directories(simbelief_bullet_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(simbelief_bullet_tests PRIVATE simbelief::bullet doctest::doctest)
  simbelief_target_options(simbelief_bullet_tests)
  add_dependencies(simbelief_bullet_tests simbelief_bullet_header_compile)
  add_test(NAME bullet COMMAND simbelief_bullet_tests)
  set_tests_properties(bullet PROPERTIES LABELS bullet TIMEOUT 300)
endif()
add_test(NAME doc_references COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/doc_references.sh ${PROJECT_SOURCE_DIR})
