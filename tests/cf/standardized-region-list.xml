<?xml version="1.0"?>
<!-- No region names: the outputs of hubrod_sweep use none (tests/test_cf.py). -->
<standardized_region_list>
   <version_number>none</version_number>
   <date>none</date>
</standardized_region_list>
