<?xml version="1.0"?>
<package format="2">
  <name>youbot_drake</name>
  <version>0.1.0</version>
  <description>Models of the youBot house mission: the youBot and the houses' scenarios.</description>
  <maintainer email="dev@example.com">youbot-drake</maintainer>
  <license>MIT</license>
</package>
