# Evaluation programs (DESIGN §6); scripts/eval.sh runs them and writes eval/report.md.
add_executable(ajar_eval_detection detection_eval.cpp)
target_compile_options(ajar_eval_detection PRIVATE -Wall -Wextra)
target_link_libraries(ajar_eval_detection PRIVATE ajar::ajar CLI11::CLI11)
