add_test(NAME deploy.scripts COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/check_deploy.sh $<TARGET_FILE:siloflow>)
set_tests_properties(deploy.scripts PROPERTIES LABELS integration TIMEOUT 300)
