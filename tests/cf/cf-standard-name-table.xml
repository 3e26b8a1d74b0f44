<?xml version="1.0"?>
<!-- The entries of the CF standard name table (version 93, 2026-03-17) that the outputs of
     hubrod_sweep use, copied from it, so that cfchecks runs without a network (tests/test_cf.py).
     A standard name not listed here is reported by cfchecks as invalid: copy its entry here. -->
<standard_name_table>
   <version_number>93</version_number>
   <last_modified>2026-03-17T10:53:20Z</last_modified>
   <entry id="time">
      <canonical_units>s</canonical_units>
      <description></description>
   </entry>
</standard_name_table>
