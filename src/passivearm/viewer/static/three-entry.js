export { Scene, PerspectiveCamera, WebGLRenderer, Color, Vector3, Group, Mesh, Line, LineBasicMaterial, LineDashedMaterial,
  MeshStandardMaterial, MeshBasicMaterial, SphereGeometry, CylinderGeometry, BufferGeometry, Float32BufferAttribute,
  AmbientLight, DirectionalLight, GridHelper, AxesHelper, Quaternion, BoxGeometry, TorusGeometry, Points, PointsMaterial } from 'three';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
