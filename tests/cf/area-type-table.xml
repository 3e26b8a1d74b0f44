<?xml version="1.0"?>
<!-- No area types: the outputs of hubrod_sweep use none (tests/test_cf.py). -->
<area_type_table>
   <version_number>none</version_number>
   <date>none</date>
</area_type_table>
