"""lmp2drake: vehicle dynamics of winged race cars on Drake."""
