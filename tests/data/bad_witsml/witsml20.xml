<?xml version="1.0"?><Log xmlns="http://www.energistics.org/energyml/data/witsmlv2" schemaVersion="2.0"><Citation/></Log>
