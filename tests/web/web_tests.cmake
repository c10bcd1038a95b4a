# The monitor page in a real browser: headless Chromium drives study/monitor/page.html as served
# by `siloflow monitor` (tests/web/test_monitor_page.py; needs /usr/bin/chromium).
add_test(NAME web.monitor_page COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/web/test_monitor_page.py $<TARGET_FILE:siloflow>)
set_tests_properties(web.monitor_page PROPERTIES LABELS integration TIMEOUT 180)
